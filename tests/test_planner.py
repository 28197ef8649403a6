"""The space-time planner against an independent brute-force search (hypothesis)."""

from __future__ import annotations

import contextlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vah.planning.astar as astar
from vah.planning import PlanFailure, Request, ReservationTable, Trajectory, plan_fleet, plan_path
from vah.world.grid import Grid


def brute(g: Grid, start, t0, wps, tab: ReservationTable, walls, horizon):
    """Layered BFS over (cell, leg) per time: earliest arrival, then fewest moves."""
    L = len(wps)
    leg = 0
    while leg < L - 1 and start == wps[leg]:
        leg += 1
    if leg == L - 1 and start == wps[-1] and tab.can_end(start, t0):
        return (t0, 0)
    layer = {(start, leg): 0}
    for t in range(t0, horizon):
        nxt: dict = {}
        done = None
        for (c, lg), m in layer.items():
            for nx in (c, *g.neighbours[c]):
                if nx != c and nx in walls:
                    continue
                if not tab.vertex_free(nx, t + 1):
                    continue
                if nx != c and ((t * g.size + nx) * g.size + c) in tab.edge:
                    continue
                nm = m + (nx != c)
                nl = lg
                while nl < L - 1 and nx == wps[nl]:
                    nl += 1
                if nl == L - 1 and nx == wps[-1] and tab.can_end(nx, t + 1):
                    done = nm if done is None else min(done, nm)
                    continue
                if nxt.get((nx, nl), 1 << 30) > nm:
                    nxt[(nx, nl)] = nm
        if done is not None:
            return (t + 1, done)
        layer = nxt
        if not layer:
            return None
    return None


def check_traj(g, tr: Trajectory, tab: ReservationTable, walls, start, t0, wps):
    n = g.size
    assert tr.t0 == t0 and tr.cells[0] == start
    for k in range(1, len(tr.cells)):
        a, b, t = tr.cells[k - 1], tr.cells[k], t0 + k - 1
        assert b == a or b in g.neighbours[a], "not a 4-connected move"
        assert not g.blocked[b]
        assert b == a or b not in walls, "entered a wall of F_plan"
        assert tab.vertex_free(b, t + 1), "vertex conflict"
        assert ((t * n + b) * n + a) not in tab.edge, "swap conflict"
    assert tab.can_end(tr.last, tr.end), "ends on a cell reserved later"
    # waypoints visited in order
    k = 0
    for c in tr.cells:
        while k < len(wps) - 1 and c == wps[k]:
            k += 1
    assert tr.last == wps[-1] and k == len(wps) - 1


BACKENDS = ["compiled", "python"]


@contextlib.contextmanager
def search_backend(name: str):
    """plan_path with its compiled loop (`vah.planning._sipp`) or its Python loop."""
    old = astar._native
    if name == "python":
        astar._native = None
    elif old is None:
        pytest.skip("the compiled search is not built (VAH_NATIVE=0)")
    try:
        yield
    finally:
        astar._native = old


@st.composite
def scenarios(draw):
    w = draw(st.integers(3, 7))
    h = draw(st.integers(3, 6))
    blocked = draw(
        st.lists(st.booleans(), min_size=w * h, max_size=w * h).map(
            lambda bs: [b and (i % 3 == 0) for i, b in enumerate(bs)]
        )
    )
    g = Grid(w, h, blocked)
    free = g.free_ids()
    if len(free) < 3:
        blocked = [False] * (w * h)
        g = Grid(w, h, blocked)
        free = g.free_ids()
    tab = ReservationTable(g.size)
    for _ in range(draw(st.integers(0, 3))):
        c = draw(st.sampled_from(free))
        cells = [c]
        for _ in range(draw(st.integers(0, 8))):
            c = draw(st.sampled_from((c, *g.neighbours[c])))
            cells.append(c)
        tab.reserve(Trajectory(draw(st.integers(0, 2)), tuple(cells)))
    starts = [c for c in free if tab.vertex_free(c, 0)]
    if not starts:
        starts = free
        tab = ReservationTable(g.size)
    s = draw(st.sampled_from(starts))
    wps = tuple(draw(st.lists(st.sampled_from(free), min_size=1, max_size=3)))
    walls = frozenset(draw(st.lists(st.sampled_from(free), max_size=3))) - {s, *wps}
    return g, tab, s, wps, walls


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=300, deadline=None)
@given(scenarios())
def test_planner_is_conflict_free_and_as_early_as_brute_force(backend, sc):
    g, tab, s, wps, walls = sc
    with search_backend(backend):
        tr = plan_path(g, s, 0, wps, tab, walls)
    want = brute(g, s, 0, list(wps), tab, walls, 3 * g.size + tab.horizon_end + 2)
    if want is None:
        assert tr is None
        return
    assert tr is not None, f"planner failed, brute force arrives at {want}"
    check_traj(g, tr, tab, walls, s, 0, wps)
    assert (tr.end, tr.moves()) == want


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=300, deadline=None)
@given(scenarios(), st.sampled_from([1.5, 2.0, 3.0]))
def test_bounded_planner_is_valid_and_within_its_weight_of_brute_force(backend, sc, w):
    """The bounded planner (RunConfig.planner): a valid trajectory exactly when one
    exists, arriving at most w times as late as the earliest (weighted A*)."""
    g, tab, s, wps, walls = sc
    with search_backend(backend):
        tr = plan_path(g, s, 0, wps, tab, walls, weight=w)
    want = brute(g, s, 0, list(wps), tab, walls, 3 * g.size + tab.horizon_end + 2)
    if want is None:
        assert tr is None
        return
    assert tr is not None, f"bounded planner failed, brute force arrives at {want}"
    check_traj(g, tr, tab, walls, s, 0, wps)
    assert want[0] <= tr.end <= w * want[0]


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=300, deadline=None)
@given(scenarios(), st.sampled_from([1.0, 2.0]))
def test_the_early_hold_check_changes_no_answer(backend, sc, w):
    """With the hold checks (`_goal_sealed`, `_holds_allow`) asked at the first and
    second expansion, not after `SEAL_AFTER` and `RELAX_AFTER`, the planner still
    agrees with brute force; and neither check rules out a trajectory brute force
    finds (they are necessary conditions)."""

    g, tab, s, wps, walls = sc
    want = brute(g, s, 0, list(wps), tab, walls, 3 * g.size + tab.horizon_end + 2)
    if want is not None:
        assert astar._holds_allow(g, s, 0, list(wps), tab.forever_from, walls)
        hw = walls | tab.parked_at(0)
        d = g.distances(wps[-1], hw)[s]
        assert not astar._goal_sealed(g, s, 0, wps[-1], tab.forever_from, walls, d)
    old = astar.SEAL_AFTER, astar.RELAX_AFTER
    astar.SEAL_AFTER, astar.RELAX_AFTER = 1, 2
    try:
        with search_backend(backend):
            tr = plan_path(g, s, 0, wps, tab, walls, weight=w)
    finally:
        astar.SEAL_AFTER, astar.RELAX_AFTER = old
    assert (tr is None) == (want is None)
    if tr is not None and w == 1.0:
        assert (tr.end, tr.moves()) == want


def test_the_hold_check_sees_a_door_held_before_the_robot_can_pass():
    """The sealed room below: held from t = 4 the door cannot be reached in time (the
    check says no); held from t = 9 it can, unless the door is a wall of the robot or
    the robot must first visit (6, 0) (then it reaches the door at t = 10)."""

    w, h = 7, 4
    blocked = [False] * w + [c != 3 for c in range(w)] + [False] * w + [False] * w
    g = Grid(w, h, blocked)
    door, goal = g.id((3, 1)), g.id((5, 3))
    for hold_from, ok in ((4, False), (9, True)):
        tab = ReservationTable(g.size)
        tab.reserve(Trajectory(hold_from - 4, (g.id((6, 0)), 5, 4, 3, door)))
        assert astar._holds_allow(g, 0, 0, [goal], tab.forever_from, frozenset()) is ok
    assert not astar._holds_allow(g, 0, 0, [goal], tab.forever_from, frozenset({door}))
    assert not astar._holds_allow(g, 0, 0, [6, goal], tab.forever_from, frozenset())


def test_the_goal_pocket_check_proves_a_parked_door_and_nothing_else():
    """A corridor 0-1-2-3-4 bound for 4: a robot holds 3 from t = 2, before the robot
    can pass (it reaches 3 at t = 3 at the earliest): sealed. Held from t = 4, it can
    pass; with a pocket larger than `SEAL_CELLS`, or the goal the start, no proof."""

    g = Grid(5, 1, [False] * 5)
    for hold_from, sealed in ((2, True), (3, True), (4, False)):
        tab = ReservationTable(g.size)
        tab.reserve(Trajectory(hold_from, (3,)))
        assert astar._goal_sealed(g, 0, 0, 4, tab.forever_from, frozenset(), 4) is sealed
        assert (plan_path(g, 0, 0, (4,), tab) is None) is sealed
    tab = ReservationTable(g.size)
    tab.reserve(Trajectory(1, (1,)))  # the pocket 2-3-4 is closed at 1
    assert astar._goal_sealed(g, 0, 0, 4, tab.forever_from, frozenset(), 4)
    old, astar.SEAL_CELLS = astar.SEAL_CELLS, 2
    try:
        assert not astar._goal_sealed(g, 0, 0, 4, tab.forever_from, frozenset(), 4)
    finally:
        astar.SEAL_CELLS = old
    assert not astar._goal_sealed(g, 4, 0, 4, tab.forever_from, frozenset(), 0)
    free = ReservationTable(g.size).forever_from
    assert astar._goal_sealed(g, 0, 0, 4, free, frozenset({1}), 4)  # closed by a wall
    # a start among the walls is no wall of the pocket (the check proves nothing then)
    assert not astar._goal_sealed(g, 0, 0, 4, free, frozenset({0}), 4)


def test_horizon_fails_cleanly():
    g = Grid(5, 1, [False] * 5)
    tab = ReservationTable(g.size)
    assert plan_path(g, 0, 0, (4,), tab, horizon=2) is None
    assert plan_path(g, 0, 0, (4,), tab).end == 4


def test_goal_holding_blocks_a_later_reserved_goal():
    g = Grid(3, 1, [False] * 3)
    tab = ReservationTable(g.size)
    tab.reserve(Trajectory(5, (2,)), hold=False)  # someone passes cell 2 at t = 5
    tr = plan_path(g, 0, 0, (2,), tab)
    # a corridor: cannot end on 2 before 5, and 2 is reserved at 5, so arrive at 6
    assert tr is not None and tr.end == 6 and tr.last == 2


def test_parked_robot_is_a_wall():
    g = Grid(3, 1, [False] * 3)
    tab = ReservationTable(g.size)
    tab.reserve(Trajectory(0, (1,)))  # parked forever on the only passage
    assert plan_path(g, 0, 0, (2,), tab) is None


def test_a_goal_sealed_by_a_robot_that_parks_later_fails_like_brute_force():
    """A 3-wide room whose only door another robot reaches and holds from t = 4: the
    static completions of every label past the table's end fail (their A* reached
    region is remembered, not searched again per label), and the answer is None, as
    the brute-force planner says; with the door held from t = 9 the robot slips by."""
    # row 0: a corridor; row 1: a wall but for the door (3, 1); rows 2-3: the room
    w, h = 7, 4
    blocked = [False] * w + [c != 3 for c in range(w)] + [False] * w + [False] * w
    g = Grid(w, h, blocked)
    door, goal = g.id((3, 1)), g.id((5, 3))
    for hold_from, want in ((4, None), (9, "path")):
        tab = ReservationTable(g.size)
        tab.reserve(Trajectory(hold_from - 4, (g.id((6, 0)), 5, 4, 3, door)))
        tr = plan_path(g, 0, 0, (goal,), tab)
        ref = brute(g, 0, 0, (goal,), tab, frozenset(), 40)
        if want is None:
            assert tr is None and ref is None
        else:
            assert tr is not None and ref is not None and tr.end == ref[0]
            check_traj(g, tr, tab, frozenset(), 0, 0, (goal,))


def test_prioritized_retries_other_orders_then_fails_clearly():
    # corridor 0-1-2 with a bay 4 under 1: A (in the bay) parks on 1, which blocks B
    # unless B is planned first; the retry moves the failing robot to the front
    g = Grid(3, 2, [False, False, False, True, False, True])
    reqs = [Request(0, 4, 0, (1,)), Request(1, 0, 0, (2,))]
    out = plan_fleet(g, reqs)
    assert out[0].last == 1 and out[1].last == 2
    assert out[1].end == 2 and out[0].end == 2  # B passes, then A enters
    # two robots swapping ends of a bare corridor: no order works
    bad = Grid(3, 1, [False] * 3)
    try:
        plan_fleet(bad, [Request(0, 0, 0, (2,)), Request(1, 2, 0, (0,))])
    except PlanFailure as err:
        assert "no trajectory for robot" in str(err) and err.robot in (0, 1)
    else:
        raise AssertionError("a swap in a corridor must fail")
