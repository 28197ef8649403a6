"""The compiled search loop (`vah.planning._sipp`) gives what the Python loop gives.

The Python loop in `vah.planning.astar.plan_path` is the reference (and the brute-force
tests in test_planner.py run both); here the two are compared on random instances
larger than brute force can check, and on whole runs, trace for trace.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vah.planning.astar as astar
from vah.planning import ReservationTable, Trajectory, plan_path
from vah.world.grid import Grid

needs_native = pytest.mark.skipif(
    astar._native is None, reason="the compiled search is not built (VAH_NATIVE=0)"
)


def test_the_compiled_loops_are_built_where_a_compiler_is():
    """With a C compiler on the machine the install builds both modules: a silent
    fall-back to the Python loops would only show as a slower run, so it is asserted
    (CI has gcc). Without one, or with VAH_NATIVE=0, the Python loops run."""
    import shutil

    import vah.planning.reservations as res
    import vah.sim.engine as engine
    import vah.trace.io as trace_io
    import vah.verification.record as record_mod
    import vah.world.grid as grid_mod

    mods = (
        astar._native,
        res._native,
        grid_mod._native,
        record_mod._native,
        engine._native,
        trace_io._native,
    )
    if os.environ.get("VAH_NATIVE", "1") == "0":
        assert mods == (None,) * len(mods)
    elif any(shutil.which(cc) for cc in ("cc", "gcc", "clang")):
        assert None not in mods, "a compiled module (setup.py) was not built"


@st.composite
def instances(draw):
    w, h = draw(st.integers(4, 14)), draw(st.integers(3, 10))
    bl = draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h))
    blocked = [b and i % 4 == 1 for i, b in enumerate(bl)]
    g = Grid(w, h, blocked)
    free = g.free_ids()
    tab = ReservationTable(g.size)
    for _ in range(draw(st.integers(0, 12))):
        c = draw(st.sampled_from(free))
        cells = [c]
        for _ in range(draw(st.integers(0, 20))):
            c = draw(st.sampled_from((c, c, *g.neighbours[c])))
            cells.append(c)
        tab.reserve(Trajectory(draw(st.integers(0, 6)), tuple(cells)), hold=draw(st.booleans()))
    t0 = draw(st.integers(0, 4))
    s = draw(st.sampled_from(free))
    wps = tuple(draw(st.lists(st.sampled_from(free), min_size=1, max_size=3)))
    walls = frozenset(draw(st.lists(st.sampled_from(free), max_size=6))) - {s}
    weight = draw(st.sampled_from([1.0, 1.5, 2.0]))
    return g, tab, s, t0, wps, walls, weight


def _both(g, tab, s, t0, wps, walls, weight, horizon=None):
    out = []
    for native in (astar._native, None):
        old = astar._native
        astar._native = native
        before = astar.STATS["expanded"]
        try:
            tr = plan_path(g, s, t0, wps, tab, walls, horizon=horizon, weight=weight)
        finally:
            astar._native = old
        out.append((None if tr is None else (tr.t0, tr.cells), astar.STATS["expanded"] - before))
    return out


@needs_native
@settings(max_examples=400, deadline=None)
@given(instances(), st.sampled_from([None, 6, 25]))
def test_the_compiled_loop_returns_the_python_loops_trajectory(case, horizon):
    """Same trajectory (or the same None) and the same number of expansions: the two
    loops visit the same labels in the same order."""
    compiled, python = _both(*case, horizon=horizon)
    assert compiled == python


@needs_native
def test_the_compiled_loop_matches_on_a_crowded_movingai_instance(maps_dir):
    """100 robots planned one after another on warehouse-10-20-10-2-1, each against
    the trajectories before it: long queues, static completions and failures."""
    from vah.world.grid import read_map

    g = read_map(maps_dir / "warehouse-10-20-10-2-1.map")
    free = g.free_ids()
    import random

    rng = random.Random(7)
    tabs = {True: ReservationTable(g.size), False: ReservationTable(g.size)}
    used: set[int] = set()
    nfound = 0
    for _ in range(100):
        s = rng.choice([c for c in free[:4000] if c not in used])
        used.add(s)
        wps = (rng.choice(free[:1500]), rng.choice(free))
        got = {}
        for native, tab in tabs.items():
            old = astar._native
            astar._native = old if native else None
            try:
                got[native] = plan_path(g, s, 0, wps, tab, weight=1.5)
            finally:
                astar._native = old
        a, b = got[True], got[False]
        assert (a is None) == (b is None)
        if a is not None:
            assert a.cells == b.cells
            nfound += 1
            tabs[True].reserve(a)
            tabs[False].reserve(b)
    assert nfound >= 50  # the instance does exercise the search


@needs_native
@pytest.mark.parametrize(
    "args",
    [
        ["-n", "12", "-c", "kill", "-m", "vah", "-s", "6", "--claims", "3"],
        ["--layout", "{maps}/warehouse-10-20-10-2-1.map", "-n", "60", "-c", "mixed", "-m", "vah"],
    ],
)
def test_whole_runs_give_the_same_trace_with_either_loop(tmp_path, maps_dir, args):
    """The CLI under VAH_NATIVE=1 and VAH_NATIVE=0: byte-identical traces."""
    args = [a.format(maps=maps_dir) for a in args]
    traces = []
    for flag in ("1", "0"):
        out = tmp_path / f"t{flag}.json"
        env = dict(os.environ, VAH_NATIVE=flag)
        subprocess.run(
            [sys.executable, "-m", "vah", "run", *args, "--trace", str(out)],
            check=True,
            env=env,
            capture_output=True,
        )
        traces.append(out.read_bytes())
    assert traces[0] == traces[1]


@pytest.mark.parametrize(
    "cfg",
    [
        dict(robots=12, seed=0, category="mixed", method="naive"),
        dict(
            robots=100,
            seed=0,
            category="mixed",
            method="vah",
            layout="{maps}/warehouse-10-20-10-2-1.map",
        ),
    ],
)
def test_a_batch_planned_in_a_new_table_gives_the_same_run(maps_dir, cfg, monkeypatch):
    """`Fleet.replan` plans a batch of most of the fleet in a new table of the other
    trajectories instead of releasing the batch from the fleet's table: the same run
    either way (forced both ways here; both runs do replan such batches)."""
    import json

    import vah.methods.base as base
    from vah.runner import RunConfig, run

    cfg = {k: v.format(maps=maps_dir) if isinstance(v, str) else v for k, v in cfg.items()}
    real = base._fresh_is_cheaper
    runs, chosen = [], []
    for forced in (True, False):

        def pick(fixed, batch, forced=forced):
            chosen.append(real(fixed, batch))
            return forced

        monkeypatch.setattr(base, "_fresh_is_cheaper", pick)
        res = run(RunConfig(**cfg))
        runs.append(json.dumps(res.trace, sort_keys=True))
    assert True in chosen  # some batch is most of the fleet
    assert runs[0] == runs[1]


@needs_native
@settings(max_examples=300, deadline=None)
@given(instances())
def test_the_compiled_hold_check_answers_as_the_python_one(case):
    """`_sipp.holds_allow` against `astar._holds_allow`'s Python BFS, also from a later
    start time (more cells closed by then) and with the waypoints reversed."""
    g, tab, s, t0, wps, walls, _ = case
    for t, w in ((t0, list(wps)), (t0 + 5, list(reversed(wps)))):
        got = astar._holds_allow(g, s, t, w, tab.forever_from, walls)
        old = astar._native
        astar._native = None
        try:
            want = astar._holds_allow(g, s, t, w, tab.forever_from, walls)
        finally:
            astar._native = old
        assert got == want


def test_distance_maps_are_left_out_of_the_cyclic_gc(maps_dir):
    """A distance map (a BFS's or a repair's) is an int32 array: the cyclic GC finds no
    object in it to walk (walking the cells of tens of thousands of maps was a GC cost
    when they were lists); the maps are still the Python BFS's."""
    import gc

    from vah.world import read_map

    g = read_map(maps_dir / "warehouse-10-20-10-2-1.map")
    free = g.free_ids()
    goal, walls = free[7], frozenset(free[100:160])
    fewer = walls - {free[120]}
    for w in (walls, fewer):  # a BFS, then a repair of it
        m = g.distances(goal, w)
        assert not [x for x in gc.get_referents(m) if not isinstance(x, type)]
        assert m.tolist() == g._bfs_python(goal, w)


@needs_native
@settings(max_examples=200, deadline=None)
@given(st.integers(2, 9), st.integers(2, 9), st.data())
def test_the_compiled_descent_is_the_python_walk(w, h, data):
    """`_sipp.descend` (the static path's walk down a map) gives the Python walk's cells,
    or None with it, for maps exact for some walls walked with others (the planner's
    case: the map lacks the held cells), the goal walled in included."""
    from array import array

    blocked = data.draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h))
    g = Grid(w, h, [b and data.draw(st.booleans()) for b in blocked])
    free = g.free_ids()
    if not free:
        return
    cells = st.sampled_from(free)
    goal, start = data.draw(cells), data.draw(cells)
    map_walls = frozenset(data.draw(st.lists(cells, max_size=4))) - {goal}
    walk_walls = map_walls | frozenset(data.draw(st.lists(cells, max_size=6)))
    d = g.distances(goal, map_walls)
    if d[start] >= (1 << 30):
        return
    saved = astar._native
    try:
        astar._native = None
        want = astar._static_path(g, start, goal, d, walk_walls)
    finally:
        astar._native = saved
    got = astar._native.descend(g.neighbours, g.size, start, goal, d, walk_walls)
    assert got == want
    assert astar._native.descend(g.neighbours, g.size, start, goal, d, tuple(walk_walls)) == want
    assert astar._static_path(g, start, goal, array("i", d), walk_walls) == want


@needs_native
@settings(max_examples=200, deadline=None)
@given(st.integers(2, 16), st.integers(2, 16), st.data())
def test_the_compiled_segment_search_is_the_python_a_star(w, h, data):
    """`_sipp.seg_search` (the static rest's A* when the walk down its map is walled in)
    gives the Python A*'s path, or when the goal cannot be reached the same cells given
    a g, for maps exact for some walls searched with more (the planner's case)."""
    blocked = data.draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h))
    g = Grid(w, h, [b and data.draw(st.booleans()) for b in blocked])
    free = g.free_ids()
    if not free:
        return
    cells = st.sampled_from(free)
    goal, start = data.draw(cells), data.draw(cells)
    map_walls = frozenset(data.draw(st.lists(cells, max_size=4))) - {goal}
    walls = (map_walls | frozenset(data.draw(st.lists(cells, max_size=24)))) - {goal}
    d = g.distances(goal, map_walls)
    if d[start] >= (1 << 30):
        return
    saved = astar._native
    try:
        astar._native = None
        want_path, want_reached = astar._seg_search(g, start, goal, d, walls)
    finally:
        astar._native = saved
    path, reached = astar._native.seg_search(g.neighbours, g.size, start, goal, d, walls)
    assert path == want_path
    if want_path is None:
        assert sorted(reached) == sorted(want_reached)
    else:
        assert reached is None
        assert not set(path) & walls and (path[-1] == goal if path else start == goal)
    # any container of walls, as the Python search's ``in``
    assert astar._native.seg_search(g.neighbours, g.size, start, goal, d, tuple(walls))[0] == path


@settings(max_examples=300, deadline=None)
@given(
    st.frozensets(st.integers(0, 60), max_size=40),
    st.frozensets(st.integers(0, 60), max_size=40),
    st.integers(0, 90),
)
def test_the_compiled_set_difference_count_is_bounded_len_xor(a, b, bound):
    """`_grid.differ` (the choice of a map to repair) is min(|a ^ b|, bound) for sets and
    frozensets either way round, and refuses what is not a set."""
    from vah.world import grid as g

    if g._native is None:
        pytest.skip("vah.world._grid is not built")
    want = min(len(a ^ b), bound)
    assert g._native.differ(a, b, bound) == want
    assert g._native.differ(set(b), a, bound) == want
    with pytest.raises(TypeError):
        g._native.differ(list(a), b, bound)


@needs_native
@settings(max_examples=300, deadline=None)
@given(instances(), st.data())
def test_the_compiled_prefix_walk_and_free_along_answer_as_the_python_loops(case, data):
    """`_sipp.prefix` (keep_prefix's walk along its reference) gives `prefer._walk`'s
    waypoint indices and moves, and `_sipp.free_along` the Python `free_along`'s
    answer, for random walks (waits, blocked and walled cells, reserved states and
    swaps) on random tables, from several start times."""
    from vah.planning import prefer
    from vah.planning import reservations as res

    g, tab, s, t0, wps, walls, _ = case
    c, ref = s, [s]
    for _ in range(data.draw(st.integers(0, 25))):
        c = data.draw(st.sampled_from((c, *g.neighbours[c], *g.free_ids()[:2])))
        ref.append(c)
    ref_t = tuple(ref)
    wp = list(wps)
    leg = data.draw(st.integers(0, len(wp) - 1))
    limit = data.draw(st.integers(0, len(ref_t)))
    got = res._native.prefix(
        ref_t, limit, t0, wp, leg, walls, g.blocked, tab.forever_from, tab.times, tab.edge, g.size
    )
    assert got == prefer._walk(g, ref_t, limit, t0, wp, leg, walls, tab)
    assert got[0][0] == leg and len(got[0]) == len(got[1]) >= 1
    tr = Trajectory(t0, ref_t)
    old = res._native
    res._native = None
    try:
        want_free = tab.free_along(tr)
    finally:
        res._native = old
    assert tab.free_along(tr) == want_free


def test_the_compiled_guard_stops_the_robots_the_python_one_stops(monkeypatch):
    """`_guarded_moves` with the compiled loops (`vah.sim._step`) and without: the same
    cells and reasons, on random plans that cross claimed and real cells, skip cells
    (not 4-connected), collide and swap."""
    import random

    import vah.sim.engine as engine
    from vah.runner.scenario import get_layout, get_scenario, new_fleet

    if engine._native is None:
        pytest.skip("vah.sim._step is not built")
    sc = get_scenario(get_layout(None, 20), 20)
    fleet = new_fleet(sc, 5)
    g = fleet.grid
    rng = random.Random(1)
    free = g.free_ids()
    seen = {"conflict": 0, "not a 4-connected move": 0, "unresolved claimed cell": 0}
    for trial in range(200):
        cells = rng.sample(free, len(fleet.robots))
        for r, c in zip(fleet.robots, cells, strict=True):
            r.pos = c
        for r in fleet.robots:
            # next cells: a neighbour, a neighbour's neighbour (a jump), or a robot's cell
            c = r.pos
            pick = rng.random()
            if pick < 0.5:
                nx = rng.choice(g.neighbours[c] or (c,))
            elif pick < 0.6:
                nx = rng.choice(free)
            elif pick < 0.8:
                nx = rng.choice(cells)
            else:
                nx = c
            r.plan = Trajectory(fleet.t - rng.randint(0, 3), (c,) * rng.randint(0, 3) + (nx,) * 2)
            r.plan = Trajectory(fleet.t, (c, nx)) if rng.random() < 0.7 else r.plan
        X = frozenset(rng.sample(free, 30))
        fleet.X, fleet.Xt = X, set(list(X)[:20])
        fleet.real = frozenset(list(X)[25:]) if trial % 2 else frozenset()
        fleet.known_real = frozenset(list(X)[28:]) if trial % 4 == 1 else frozenset()
        fleet._xt_frozen = None
        compiled = engine._guarded_moves(fleet)
        monkeypatch.setattr(engine, "_native", None)
        python = engine._guarded_moves(fleet)
        monkeypatch.undo()
        assert compiled[0] == python[0]
        assert compiled[1] == python[1]
        for y in compiled[1].values():
            if y in seen:
                seen[y] += 1
    assert all(seen.values()), seen  # every kind of stop was met


def test_settle_leaves_no_conflict_and_checks_its_input():
    from vah.sim import engine

    if engine._native is None:
        pytest.skip("vah.sim._step is not built")
    settle = engine._native.settle
    want, pos = [1, 0, 5, 5, 7], [0, 1, 4, 6, 7]  # a swap, two onto 5, one waiting
    assert settle(want, pos, 8) == [0, 1, 2, 3]
    assert want == pos
    want = [2, 2]
    assert settle(want, [1, 3], 4) == [0, 1] and want == [1, 3]
    with pytest.raises(ValueError):
        settle([9], [0], 4)
    with pytest.raises(ValueError):
        settle([0, 1], [0], 4)
    assert settle([1, 2], [0, 1], 4) == []  # a follower is no conflict (the leader moves on)


def test_the_recorders_columns_are_the_python_ones(monkeypatch):
    import vah.sim.record as record
    from vah.runner.scenario import get_layout, get_scenario, new_fleet
    from vah.verification.roles import Role

    if record._native is None:
        pytest.skip("vah.sim._step is not built")
    sc = get_scenario(get_layout(None, 12), 12)
    fleet = new_fleet(sc, 7)
    rec = record.Recorder(fleet)
    steps = [rec.record(fleet)]
    fleet.robots[3].role, fleet.robots[5].standoff = Role.VERIFY, fleet.robots[0].pos
    fleet.Xt = {fleet.robots[1].pos, 17}
    steps.append(rec.record(fleet))
    monkeypatch.setattr(record, "_native", None)
    rec2 = record.Recorder(fleet)
    fleet.robots[3].role, fleet.robots[5].standoff = None, None
    fleet.Xt = set()
    want = [rec2.record(fleet)]
    fleet.robots[3].role, fleet.robots[5].standoff = Role.VERIFY, fleet.robots[0].pos
    fleet.Xt = {fleet.robots[1].pos, 17}
    want.append(rec2.record(fleet))
    assert steps == want
    assert steps[0]["roles"] is None and steps[1]["roles"][3] == Role.VERIFY
    assert steps[1]["standoffs"][5] == list(fleet.grid.cell(fleet.robots[0].pos))
    assert steps[1]["unresolved"] and not steps[0]["unresolved"]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 9), st.lists(st.integers(0, 5), min_size=1, max_size=7))),
    st.integers(0, 20),
    st.data(),
)
def test_the_recorders_plans_are_the_python_ones(plans, t, data):
    """`_step.plans`: each listed robot's plan from t (the whole plan before t0, the
    last cell after its end) as (x, y) lists, keyed by str(i), in the order asked."""
    from types import SimpleNamespace

    import vah.sim.record as record

    if record._native is None:
        pytest.skip("vah.sim._step is not built")
    robots = [SimpleNamespace(plan=Trajectory(t0, tuple(c))) for t0, c in plans]
    ids = data.draw(st.lists(st.integers(0, len(robots) - 1), unique=True)) if robots else []
    xy = [[c % 3, c // 3] for c in range(6)]
    got = record._native.plans(robots, ids, t, xy)
    want = {str(i): [xy[c] for c in robots[i].plan.suffix(t).cells] for i in ids}
    assert got == want and list(got) == list(want)
    assert all(a is b for i in ids for a, b in zip(got[str(i)], want[str(i)], strict=True))


@needs_native
@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from([0, 1, 7, 300, 300, 2**70, 2**70 + 1]), max_size=30))
def test_the_compiled_move_count_is_trajectory_moves(cells):
    from operator import ne

    tr = Trajectory(0, tuple(cells) or (0,))
    c = tr.cells
    assert astar._native.count_moves(c) == sum(map(ne, c, c[1:])) == tr.moves()


@needs_native
@settings(max_examples=300, deadline=None)
@given(
    st.frozensets(st.integers(0, 80), max_size=60),
    st.integers(0, 40),
    st.integers(0, 70),
    st.integers(0, 30),
)
def test_the_compiled_free_time_row_is_the_python_loops(reserved, t0, hi, extra):
    """`Times.free_row` (plan_path's E rows) gives the Python loop's row: the earliest
    unreserved time from each t0 + i, nxt0 where only reserved times follow up to the
    window's end, INF past ``hi``. Cell 1's neighbours' times must not leak in."""
    from vah.world.grid import INF

    table = ReservationTable(3)
    if table._nat is None:
        pytest.skip("the compiled reservation table is not built")
    for t in sorted(reserved):
        table.reserve(Trajectory(t, (1,)), hold=False)
        table.reserve(Trajectory(t + 1, (0,)), hold=False)
    span = hi + extra
    for nxt0 in (t0 + span if extra == 0 else INF, INF):
        want = astar._ints(t0, t0 + hi) + [INF] * (span - hi)
        for x in reversed(table.times_between(1, t0, t0 + hi)):
            i = x - t0
            want[i] = want[i + 1] if i + 1 < hi else nxt0
        assert table.times.free_row(1, t0, hi, span, nxt0) == want
    with pytest.raises(ValueError):
        table.times.free_row(1, t0, span + 1, span, INF)
