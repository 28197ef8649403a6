"""Scale pieces (issue 12): allocation by one BFS per station, station capacity,
incremental reservations, the BFS kernel."""

from __future__ import annotations

import collections
import importlib
import sys

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from vah.world import allocate, load_layout, station_quotas
from vah.world.allocation import Allocation, Job
from vah.world.grid import INF


def old_allocate(layout, robots):
    """The allocation as it was before issue 12: one BFS per (robot, drop-off) pair."""
    g = layout.grid
    starts = [g.id(c) for c in layout.starts[:robots]]
    pickups = [g.id(c) for c in layout.pickups]
    drops = [g.id(c) for c in layout.dropoffs]
    quotas = station_quotas(robots, len(pickups))
    slots = [s for s, q in enumerate(quotas) for _ in range(q)]
    big = float(g.size * 4)

    def d(a, b):
        v = g.distances(b)[a]
        return big if v >= INF else float(v)

    cost = np.array([[d(st, pickups[s]) for s in slots] for st in starts])
    rows, cols = linear_sum_assignment(cost)
    station_of = [0] * robots
    for r, c in zip(rows, cols, strict=True):
        station_of[r] = slots[c]
    cost2 = np.array([[d(pickups[station_of[i]], dj) for dj in drops] for i in range(robots)])
    rows2, cols2 = linear_sum_assignment(cost2)
    drop_of = [0] * robots
    for r, c in zip(rows2, cols2, strict=True):
        drop_of[r] = drops[c]
    jobs = tuple(Job(pickups[station_of[i]], drop_of[i], station_of[i]) for i in range(robots))
    return Allocation(tuple(starts), jobs)


@pytest.mark.parametrize("robots", [1, 5, 12])
def test_allocation_equals_the_per_pair_way_on_the_default_layout(robots):
    lay = load_layout()
    assert allocate(lay, robots) == old_allocate(lay, robots)


@pytest.mark.parametrize("robots, seed", [(20, 0), (37, 4), (60, 1)])
def test_allocation_equals_the_per_pair_way_on_a_movingai_map(maps_dir, robots, seed):
    lay = load_layout(maps_dir / "warehouse-10-20-10-2-1.map", robots=robots, seed=seed)
    assert allocate(lay, robots) == old_allocate(lay, robots)


def test_generated_stations_fill_the_map_then_say_how_many_fit(maps_dir):
    from vah.errors import LayoutError

    mp = maps_dir / "warehouse-10-20-10-2-1.map"
    small = load_layout(mp, robots=20, seed=3)
    # a fleet the seeded random draw cannot host is packed row by row instead
    big = load_layout(mp, robots=350, seed=3)
    g = big.grid
    cells = big.pickups + big.dropoffs + big.starts
    assert len(set(cells)) == 3 + 2 * 350 and len(small.dropoffs) == 20
    ids = {g.id(c) for c in cells}
    for c in ids:  # spaced: no two stations 8-adjacent
        x, y = g.cell(c)
        assert not any(
            g.id((x + dx, y + dy)) in ids for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy
        )
    assert allocate(big, 350) == allocate(load_layout(mp, robots=350, seed=3), 350)
    with pytest.raises(LayoutError) as e:
        load_layout(mp, robots=500, seed=0)
    msg = str(e.value)
    assert "\n" not in msg and "at most 358 robots" in msg and "500 robots need 1003" in msg


# -- incremental reservation table --------------------------------------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from vah.planning import ReservationTable, Trajectory, plan_path  # noqa: E402
from vah.world.grid import Grid  # noqa: E402

_G = Grid(5, 4, [False] * 20)


@st.composite
def trajectories(draw):
    c = draw(st.integers(0, 19))
    cells = [c]
    for _ in range(draw(st.integers(0, 10))):
        c = draw(st.sampled_from((c, *_G.neighbours[c])))
        cells.append(c)
    return Trajectory(draw(st.integers(0, 5)), tuple(cells)), draw(st.booleans())


@settings(max_examples=200, deadline=None)
@given(st.lists(trajectories(), min_size=1, max_size=8), st.data())
def test_release_then_reserve_equals_a_rebuild(trs, data):
    tab = ReservationTable(_G.size)
    for tr, hold in trs:
        tab.reserve(tr, hold)
    # release a random subset (duplicates included), one at a time
    gone = data.draw(st.lists(st.integers(0, len(trs) - 1), unique=True))
    for k in gone:
        tab.release(*trs[k])
    kept = [trs[k] for k in range(len(trs)) if k not in gone]
    ref = ReservationTable(_G.size)
    for tr, hold in kept:
        ref.reserve(tr, hold)
    assert tab.state() == ref.state()
    # and a copy then re-adding the released ones equals the full table
    back = tab.copy()
    for k in gone:
        back.reserve(*trs[k])
    full = ReservationTable(_G.size)
    for tr, hold in trs:
        full.reserve(tr, hold)
    assert back.state() == full.state()
    # the planner sees the same world in both
    assert plan_path(_G, 0, 0, (19,), tab) == plan_path(_G, 0, 0, (19,), ref)


def test_release_of_an_unreserved_trajectory_is_an_error():
    tab = ReservationTable(_G.size)
    with pytest.raises(KeyError):
        tab.release(Trajectory(0, (1, 2)))


# -- fallback of prioritized planning --------------------------------------------

from vah.planning import PlanFailure, Request, plan_fleet, plan_fleet_or_wait  # noqa: E402


def conflict_free(trs, horizon):
    """No two trajectories (holding their last cell) share a cell or swap."""
    trs = list(trs)
    for t in range(horizon):
        at = [tr.at(t) for tr in trs]
        assert len(set(at)) == len(at), f"vertex conflict at t={t}"
        nxt = [tr.at(t + 1) for tr in trs]
        moves = {(a, b) for a, b in zip(at, nxt, strict=True) if a != b}
        assert not any((b, a) in moves for a, b in moves), f"swap at t={t}"


def test_fallback_plans_who_can_and_leaves_the_rest_waiting():
    g = Grid(4, 1, [False] * 4)
    reqs = [Request(0, 0, 0, (3,)), Request(1, 3, 0, (1,))]
    with pytest.raises(PlanFailure):
        plan_fleet(g, reqs)
    out, waiting = plan_fleet_or_wait(g, reqs)
    assert waiting == [0] and out[0] == Trajectory.wait(0, 0)
    assert out[1].last == 1
    conflict_free(out.values(), 20)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 9))
def test_fallback_is_always_collision_free(seed, robots):
    rng = np.random.default_rng(seed)
    row = [False, False, True, False, False]
    g = Grid(5, 3, row + [False] * 5 + row)  # two rooms joined by a one-cell door
    free = g.free_ids()
    cells = rng.permutation(free)
    starts, goals = cells[:robots], rng.permutation(free)[:robots]
    reqs = [
        Request(i, int(s), 0, (int(t),)) for i, (s, t) in enumerate(zip(starts, goals, strict=True))
    ]
    out, waiting = plan_fleet_or_wait(g, reqs, rng=np.random.default_rng(seed))
    assert sorted(out) == list(range(robots))
    conflict_free(out.values(), 3 * g.size + 40)
    for r in waiting:
        assert out[r].cells == (reqs[r].start,)
    for r in set(range(robots)) - set(waiting):
        assert out[r].last == reqs[r].waypoints[-1]


@pytest.mark.parametrize("walls_every", [0, 7, 3])
def test_compiled_bfs_equals_the_python_loop(maps_dir, walls_every):
    from vah.world import read_map

    g = read_map(maps_dir / "warehouse-10-20-10-2-1.map")
    free = g.free_ids()
    walls = frozenset(free[::walls_every]) if walls_every else frozenset()
    for goal in free[1::997]:
        if goal in walls:
            continue
        assert g._bfs_csgraph(goal, walls) == g._bfs_python(goal, walls)


@pytest.mark.parametrize("compiled", [True, False])
@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([0, 3, 60, 900, 3000]))
def test_point_distance_equals_the_bfs_map(maps_dir, compiled, seed, nwalls):
    """`Grid.distance` (downhill walk, else A* on the wall-free map; both compiled,
    `_grid.point`, or in Python) is the BFS map's value, INF where walls cut a from b."""
    import vah.world.grid as grid_mod

    if compiled and grid_mod._native is None:
        pytest.skip("vah.world._grid is not built")
    g = _map_grid(maps_dir)
    rng = np.random.default_rng(seed)
    free = np.array(g.free_ids())
    walls = (
        frozenset(int(c) for c in rng.choice(free, nwalls, replace=False))
        if nwalls
        else frozenset()
    )
    saved = grid_mod._native
    grid_mod._native = saved if compiled else None
    try:
        for a, b in rng.choice(free, (5, 2)):
            a, b = int(a), int(b)
            want = INF if b in walls else g._bfs_python(b, walls)[a]
            assert g.distance(a, b, walls) == want
    finally:
        grid_mod._native = saved


@pytest.mark.parametrize("walls_at", ["roots", "cols"])
def test_distance_rows_equal_bfs_maps_with_the_wall_end_open(maps_dir, walls_at):
    """`Grid.distance_rows`: a root (or a col) on a wall is left (or reached) as if it were
    not a wall; every other wall is never entered."""
    g = _map_grid(maps_dir)
    rng = np.random.default_rng(7)
    free = [int(c) for c in rng.permutation(g.free_ids())]
    roots, cols = free[:25], free[25:60]
    walls = frozenset(free[60:800]) | frozenset((roots if walls_at == "roots" else cols)[:8])
    m = g.distance_rows(roots, cols, walls, walls_at=walls_at)
    for a, r in enumerate(roots):
        for b, c in enumerate(cols):
            assert m[a, b] == g.distances(c, walls - {r, c})[r]
    assert (m < INF).any() and (m >= INF).any()  # both kinds occur


def _map_grid(maps_dir):
    from vah.world import read_map

    return read_map(maps_dir / "warehouse-10-20-10-2-1.map")


@pytest.mark.parametrize(
    ("method", "category", "seed"),
    [("vah", "mixed", 1), ("vah", "kill", 6), ("vah-plus", "low", 1), ("vah", "high", 3)],
)
def test_digest_inputs_keep_the_run_and_name_each_record(method, category, seed):
    """record_inputs="digest": the same run and answers, each call's input replaced by the
    SHA-256 of the record's JSON (the full record's, recomputed from a full trace). The
    digest run splices its JSON from trajectories made once per plan
    (`dump_json_spliced`); vah-plus's extended records take the whole dump."""
    import hashlib

    from vah.api import RunConfig, run, validate_trace
    from vah.verification import VInput
    from vah.verification.plus import PlusInput

    cfg = RunConfig(robots=12, seed=seed, method=method, category=category, record_plans=False)
    assert cfg.full_inputs() and not cfg.model_copy(update={"robots": 200}).full_inputs()
    full = run(cfg)
    dig = run(cfg.model_copy(update={"record_inputs": "digest"}))
    assert dig.metrics == full.metrics and dig.trace["steps"] == full.trace["steps"]
    assert validate_trace(dig.trace) == []
    a, b = full.trace["verifier_calls"], dig.trace["verifier_calls"]
    assert len(a) == len(b) > 0
    for x, y in zip(a, b, strict=True):
        assert "input" not in y and x["answer"] == y["answer"]
        kind = PlusInput if method == "vah-plus" else VInput
        raw = kind.model_validate(x["input"]).model_dump_json().encode()
        assert y["input_digest"] == hashlib.sha256(raw).hexdigest() and y["input_bytes"] == len(raw)


# -- vectorised tables and draws: the same as the per-cell loops they replaced ----------


def _visibility_loop(grid, rho):
    """Visibility as the per-cell Bresenham scan builds it (the reference)."""
    from vah.sensing.visibility import bresenham

    w, h, bl = grid.width, grid.height, grid.blocked
    seen, by = [], [[] for _ in range(grid.size)]
    for p in range(grid.size):
        out = []
        if not bl[p]:
            px, py = p % w, p // w
            for cy in range(max(0, py - rho), min(h, py + rho + 1)):
                for cx in range(max(0, px - rho), min(w, px + rho + 1)):
                    c = cy * w + cx
                    line = bresenham((px, py), (cx, cy))
                    if not bl[c] and all(not bl[y * w + x] for x, y in line[1:-1]):
                        out.append(c)
                        by[c].append(p)
        seen.append(tuple(out))
    return tuple(seen), tuple(tuple(b) for b in by)


@pytest.mark.parametrize("rho", [0, 1, 2, 3])
def test_visibility_tables_equal_the_per_cell_scan(maps_dir, rho):
    from vah.sensing.visibility import Visibility
    from vah.world import read_map

    for g in (load_layout(None).grid, read_map(maps_dir / "warehouse-10-20-10-2-1.map")):
        v = Visibility(g, rho)
        assert (v.seen, v.seen_by) == _visibility_loop(g, rho)
        assert all(v.seen_sets[p] == frozenset(v.seen[p]) for p in range(g.size))


def _stick_loop(st, i, length, rng):
    """`_stick` as the per-cell scan draws it (the reference)."""
    from vah.claims.generators import Redraw, _eligible

    g, ok = st.grid, _eligible(st)
    w, h = g.width, g.height
    path = st.trusted[i].cells
    across, along = [], []
    for k in range(1, len(path)):
        c, prev = path[k], path[k - 1]
        if c == prev:
            continue
        travel_h = abs(c - prev) == 1
        x, y = c % w, c // w
        for horizontal in (True, False):
            runs = across if horizontal != travel_h else along
            for off in range(length):
                if horizontal:
                    x0 = x - off
                    run = (
                        tuple(y * w + x0 + d for d in range(length))
                        if x0 >= 0 and x0 + length <= w
                        else None
                    )
                else:
                    y0 = y - off
                    run = (
                        tuple((y0 + d) * w + x for d in range(length))
                        if y0 >= 0 and y0 + length <= h
                        else None
                    )
                if run is not None and all(ok(r) for r in run):
                    runs.append(run)
    pool = sorted(set(across)) or sorted(set(along))
    if not pool:
        raise Redraw("no room for a stick on a remaining trajectory")
    return list(pool[int(rng.integers(len(pool)))])


@pytest.mark.parametrize("t_h", [1, 25])
def test_sticks_and_feasibility_equal_the_per_cell_scan(maps_dir, t_h):
    from vah.claims.generators import Redraw, _stick, feasible_jobs
    from vah.runner.run import claim_state
    from vah.runner.scenario import get_layout, get_scenario

    sc = get_scenario(get_layout(str(maps_dir / "warehouse-10-20-10-2-1.map"), 40), 40)
    st = claim_state(sc, t_h)
    for i in range(st.n):
        for length in (1, 2, 3, 5):
            got, want = [], []
            for fn, out in ((_stick, got), (_stick_loop, want)):
                try:
                    out.append(fn(st, i, length, np.random.default_rng(i * 10 + length)))
                except Redraw as err:
                    out.append(str(err))
            assert got == want
    g = st.grid
    rng = np.random.default_rng(t_h)
    for _ in range(6):  # random claims: the labelling answers as one BFS per robot and leg
        claim = {int(c) for c in rng.choice(g.free_ids(), size=300, replace=False)} - set(st.pos)
        parked = frozenset(st.pos[i] for i in range(st.n) if st.delivered[i])
        walls = frozenset(claim) | parked
        want = []
        for i in range(st.n):
            if st.delivered[i]:
                continue
            j, at = st.jobs[i], st.pos[i]
            for goal in [j.dropoff] if st.carrying[i] else [j.pickup, j.dropoff]:
                if g.distances(goal, walls)[at] >= INF:
                    want.append(i)
                    break
                at = goal
        assert feasible_jobs(st, claim) == want


def test_planner_choice_by_fleet_size_is_recorded_in_the_trace():
    from vah import api
    from vah.runner.config import BOUNDED_FROM, BOUNDED_WEIGHT, RunConfig

    assert RunConfig(robots=12).planner_kind() == "exact"  # the paper's fleets
    assert RunConfig(robots=BOUNDED_FROM - 1).plan_weight() == 1.0
    assert RunConfig(robots=BOUNDED_FROM).planner_kind() == "bounded"
    assert RunConfig(robots=BOUNDED_FROM, planner="exact").plan_weight() == 1.0
    for planner, name, weight in (("auto", "exact", 1.0), ("bounded", "bounded", BOUNDED_WEIGHT)):
        res = api.run(RunConfig(robots=12, method="vah", category="mixed", seed=3, planner=planner))
        assert res.status == "ok"
        assert res.trace["planner"] == {"name": name, "weight": weight}
        assert api.validate_trace(res.trace) == []


def test_whole_fleet_replan_falls_back_only_with_the_bounded_planner(monkeypatch):
    """Prioritized planning failing in every order: the bounded planner's fleets go on
    with one-at-a-time plans (valid traces), the exact planner's stay infeasible."""
    from vah import api
    from vah.methods import base
    from vah.planning import PlanFailure
    from vah.runner.config import RunConfig

    real = base.plan_fleet

    def fail(grid, reqs, *a, **k):
        if reqs and reqs[0].t0 > 0:  # Naive's replan at t_H, not the t = 0 plan
            raise PlanFailure("every order failed (forced)", reqs[0].robot)
        return real(grid, reqs, *a, **k)

    monkeypatch.setattr(base, "plan_fleet", fail)
    cfg = RunConfig(robots=12, method="naive", category="mixed", seed=2)
    assert api.run(cfg).status == "infeasible"
    res = api.run(cfg.model_copy(update={"planner": "bounded"}))
    assert res.status == "ok"
    assert res.trace["counters"]["fallback_plans"] == 1
    assert api.validate_trace(res.trace) == []


def test_planning_service_batches_try_two_orders_only_with_the_bounded_planner(monkeypatch):
    """`Fleet.plan`'s batch asks `plan_fleet` for at most `BATCH_ORDERS` orders with the
    bounded planner and for every order with the exact one; both runs stay valid."""
    from vah import api
    from vah.methods import base
    from vah.runner.config import RunConfig

    real, seen = base.Fleet.replan, []

    def spy(self, robots, every_order=False, max_orders=None):
        if sys._getframe(1).f_code.co_name == "plan":  # the planning service's batch
            seen.append(max_orders)
        return real(self, robots, every_order, max_orders)

    monkeypatch.setattr(base.Fleet, "replan", spy)
    cfg = RunConfig(robots=12, method="vah", category="mixed", seed=2)
    for planner, want in (("exact", None), ("bounded", base.BATCH_ORDERS)):
        seen.clear()
        res = api.run(cfg.model_copy(update={"planner": planner}))
        assert res.status == "ok" and api.validate_trace(res.trace) == []
        assert seen and set(seen) == {want}
    assert base.BATCH_ORDERS == 2


def test_replans_auto_is_local_from_100_robots_and_recorded():
    from vah.runner import RunConfig

    assert not RunConfig(robots=12).local_replans()
    assert RunConfig(robots=100).local_replans()
    assert RunConfig(robots=12, replans="local").local_replans()
    assert not RunConfig(robots=100, replans="all").local_replans()


@pytest.mark.parametrize("cat,seed", [("high", 9), ("mixed", 2), ("low", 4)])
def test_local_replans_runs_are_valid_and_deterministic(cat, seed):
    """`replans="local"` (large fleets' E0) on the paper's grid: valid traces, the same
    bytes twice, the choice in the trace, and never more planner calls than `all`."""
    from vah.runner import RunConfig, run
    from vah.trace import validate_trace
    from vah.trace.io import dumps

    cfg = RunConfig(robots=12, category=cat, seed=seed, method="vah", replans="local")
    a, b = run(cfg), run(cfg)
    assert a.status == "ok" and validate_trace(a.trace) == []
    assert dumps(a.trace) == dumps(b.trace)
    assert a.trace["replans"] == "local"
    every = run(cfg.model_copy(update={"replans": "all"}))
    assert every.trace["replans"] == "all"
    assert a.trace["counters"]["plan_calls"] <= every.trace["counters"]["plan_calls"]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([0, 40, 300]), st.integers(1, 2))
def test_local_replans_via_bound_is_a_lower_bound(maps_dir, seed, nwalls, legs):
    """`_via_bound` (local replans' test, walled maps of the seen cells) never exceeds
    the true shortest route through the targets that passes a seen cell on some leg."""
    from vah.methods.vah import _via_bound

    g = _map_grid(maps_dir)
    rng = np.random.default_rng(seed)
    free = np.array(g.free_ids())
    pick = [int(c) for c in rng.choice(free, nwalls + legs + 4, replace=False)]
    walls = frozenset(pick[:nwalls])
    p, targets, seen = pick[nwalls], tuple(pick[nwalls + 1 : nwalls + 1 + legs]), pick[-3:]
    maps = [g.distances(c, walls) for c in seen]
    stops = [p, *targets]
    d = [g.distances(b, walls)[a] for a, b in zip(stops, stops[1:], strict=False)]
    true = INF
    for c in seen:
        dc = g.distances(c, walls)
        for k in range(legs):
            via = sum(d) - d[k] + dc[stops[k]] + dc[stops[k + 1]]
            true = min(true, via)
    bound = _via_bound(g, p, targets, maps)
    assert bound <= true
    if not walls:
        assert bound == true  # wall-free, the bound is the route itself


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([0, 40, 300]), st.integers(1, 2), st.booleans())
def test_local_replans_route_lengths_are_exact(maps_dir, seed, nwalls, legs, hub):
    """`_route_lengths` (local replans' exact test) gives the shortest route through
    the legs with the walls before the scan and with the seen cells freed, as BFS does,
    whether a leg reads a hub's map or searches point to point."""
    from vah.methods.vah import _route_lengths

    g = _map_grid(maps_dir)
    rng = np.random.default_rng(seed)
    free = np.array(g.free_ids())
    pick = [int(c) for c in rng.choice(free, nwalls + legs + 4, replace=False)]
    walls = frozenset(pick[:nwalls])
    stops, seen = tuple(pick[nwalls : nwalls + 1 + legs]), pick[-3:]
    before = walls | frozenset(seen)
    maps = [g.distances(c, walls) for c in seen]
    hubs = set(stops[1:]) if hub else set()

    def bfs(w):
        d = [g.distances(b, w)[a] for a, b in zip(stops, stops[1:], strict=False)]
        return sum(d) if max(d) < INF else INF

    fb, fn = _route_lengths(g, stops, before, maps, hubs)
    assert min(fb, INF) == bfs(before)
    assert min(fn, INF) == bfs(walls)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.lists(st.integers(0, 12), min_size=1, max_size=12), min_size=1, max_size=5),
    st.lists(
        st.tuples(st.integers(0, 4), st.integers(-3, 16), st.sets(st.integers(0, 12))), max_size=20
    ),
    st.integers(1, 3),
)
def test_local_replans_meets_is_the_suffix_test(plans, asks, bound):
    """`_meets` (the scan screen) answers as ``plan.suffix(t)`` passing a cell does,
    whatever its set cache holds: plans asked again, a cache cleared when full, and a
    plan made again with the same cells."""
    import vah.methods.vah as vm

    keep = vm.CELL_SETS
    vm.CELL_SETS = bound
    try:
        sets: dict = {}
        trs = [Trajectory(t0, tuple(cells)) for t0, cells in enumerate(plans)]
        for k, t, cells in asks:
            tr = trs[k % len(trs)]
            if k == 4:  # a plan made again: a new tuple, same cells
                tr = trs[0] = Trajectory(tr.t0, tuple(list(tr.cells)))
            want = not frozenset(cells).isdisjoint(tr.suffix(t).cells)
            assert vm._meets(tr, t, frozenset(cells), sets) == want
            assert len(sets) <= bound
    finally:
        vm.CELL_SETS = keep


def _doomed_instance(seed, robots):
    """Robots between parked ones on a grid with shelves: some goals are parked on
    (those robots fail in every order), some robots block each other."""
    rng = np.random.default_rng(seed)
    g = Grid(6, 4, [bool(x) for x in rng.random(24) < 0.15])
    free = [int(c) for c in rng.permutation(g.free_ids())]
    parked = free[:2]
    table = ReservationTable(g.size)
    for c in parked:
        table.reserve(Trajectory.wait(0, c))
    rest = free[2:]
    starts = rest[:robots]
    goals = [int(x) for x in rng.choice(free, size=len(starts), replace=False)]
    reqs = [Request(i, s, 0, (t,)) for i, (s, t) in enumerate(zip(starts, goals, strict=True))]
    return g, table, reqs


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 7))
def test_stopping_when_doomed_changes_nothing_but_the_message(seed, robots):
    """`plan_fleet(stop_when_doomed=True)` returns the same plans, fails exactly when the
    full retries fail, leaves the table as given and the RNG where the full retries do."""
    g, table, reqs = _doomed_instance(seed, robots)
    outcome = []
    for stop in (False, True):
        tb = table.copy()
        rng = np.random.default_rng(seed)
        try:
            got = plan_fleet(g, reqs, rng=rng, table=tb, stop_when_doomed=stop)
        except PlanFailure:
            got = None
            assert tb.state() == table.state()  # a failure leaves the table as given
        outcome.append((got, tb.state() if got is not None else None, rng.integers(1 << 30)))
    assert outcome[0] == outcome[1]


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 7), st.integers(1, 3))
def test_planning_at_most_k_orders_is_the_full_retries_cut_short(seed, robots, k):
    """`plan_fleet(max_orders=k)` returns what the full retries return whenever they
    succeed within k orders, fails otherwise, and draws the same random orders (the RNG
    ends where the full retries' failure leaves it); a failure leaves the table as given."""
    prioritized = importlib.import_module("vah.planning.prioritized")
    g, table, reqs = _doomed_instance(seed, robots)
    counted = []
    real = prioritized._one_order

    def counting(*a, **kw):
        counted.append(1)
        return real(*a, **kw)

    outcome = []
    for limit in (None, k):
        tb = table.copy()
        rng = np.random.default_rng(seed)
        counted.clear()
        prioritized._one_order = counting
        try:
            got = plan_fleet(g, reqs, rng=rng, table=tb, stop_when_doomed=True, max_orders=limit)
        except PlanFailure:
            got = None
            assert tb.state() == table.state()
        finally:
            prioritized._one_order = real
        outcome.append((got, tb.state() if got is not None else None, rng.integers(1 << 30)))
        if limit is None:
            full_orders = len(counted)
        else:
            assert len(counted) <= k
    if outcome[0][0] is not None and full_orders <= k:
        assert outcome[1] == outcome[0]  # succeeded within k orders: the same everything
    elif outcome[0][0] is None:
        assert outcome[1] == outcome[0]  # every order fails: the same failure and RNG
    else:
        assert outcome[1][0] is None  # the full retries needed a later order


def test_max_orders_below_one_is_refused():
    g, table, reqs = _doomed_instance(0, 3)
    with pytest.raises(ValueError, match="max_orders"):
        plan_fleet(g, reqs, table=table, max_orders=0)


def test_a_robot_whose_goal_is_parked_on_stops_the_order_retries():
    from vah.planning.astar import STATS

    g = Grid(8, 1, [False] * 8)
    table = ReservationTable(g.size)
    table.reserve(Trajectory.wait(0, 7))  # parked on robot 3's goal
    reqs = [Request(i, 2 * i, 0, (2 * i + 1,)) for i in range(4)]
    searches = []
    for stop in (False, True):
        before = STATS["searches"]
        with pytest.raises(PlanFailure):
            plan_fleet(g, reqs, rng=np.random.default_rng(0), table=table, stop_when_doomed=stop)
        searches.append(STATS["searches"] - before)
    assert searches[1] < searches[0]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 7))
def test_a_skipped_replan_draws_the_orders_a_failed_one_draws(seed, robots):
    """`draw_failed_orders` leaves the RNG where `plan_fleet` leaves it when every order
    fails (`Fleet.skip_replan` relies on it to keep the run's RNG)."""
    from vah.planning import draw_failed_orders

    g, table, reqs = _doomed_instance(seed, robots)
    rng = np.random.default_rng(seed)
    try:
        plan_fleet(g, reqs, rng=rng, table=table.copy(), stop_when_doomed=True, max_orders=2)
        return  # this instance has a plan: nothing to compare
    except PlanFailure:
        pass
    other = np.random.default_rng(seed)
    draw_failed_orders(other, len(reqs))
    assert rng.integers(1 << 30) == other.integers(1 << 30)


class _StuckFleet:
    """Just what the engine's guard fallback reads: robot 1 stays unplanned."""

    def __init__(self, fail: bool):
        from vah.methods.base import IDLE, JOB

        self.robots = [type("R", (), {"purpose": p})() for p in (JOB, JOB, IDLE, JOB)]
        self.stale = {1}
        self.fail = fail
        self.calls = []
        self.stalled = []
        self.counters = {}
        self.t = 0
        self.guard_fails = 0
        self.guard_retry_at = 0

    def plan(self, robots, fresh=()):
        self.calls.append(("plan", tuple(robots)))

    def replan(self, robots, **kw):
        self.calls.append(("replan", tuple(robots), kw))
        if self.fail:
            raise PlanFailure("no", 1)

    def skip_replan(self, robots):
        self.calls.append(("skip", tuple(robots)))

    def stall(self, i):
        self.stalled.append(i)


@pytest.mark.parametrize("fail", [False, True])
def test_the_guard_replans_every_mover_in_at_most_two_orders(fail):
    engine = importlib.import_module("vah.sim.engine")
    f = _StuckFleet(fail)
    engine._replan_after_guard(f, [1])
    assert f.calls[0] == ("plan", (1,))
    assert f.calls[1] == ("replan", (0, 1, 3), {"max_orders": engine.GUARD_ORDERS})
    assert engine.GUARD_ORDERS == 2
    assert f.stalled == ([1] if fail else [])
    assert f.stale == ({1} if fail else set())
    assert f.counters.get("stalled", 0) == (1 if fail else 0)


def test_failed_replans_of_every_mover_back_off_and_a_success_resets():
    """After k failures in a row the replan of every mover is tried again no sooner
    than min(2^k, GUARD_BACKOFF) steps later; in between it is skipped (the robots
    still stall); a success resets the count."""
    engine = importlib.import_module("vah.sim.engine")
    f = _StuckFleet(True)
    tried = []
    for t in range(800):
        f.t, f.calls = t, []
        f.stale = {1}
        engine._replan_after_guard(f, [1])
        kinds = [c[0] for c in f.calls]
        assert kinds[0] == "plan" and kinds[1] in ("replan", "skip")
        if kinds[1] == "replan":
            tried.append(t)
    assert tried == [0, 2, 6, 14, 30, 62, 126, 254, 510, 766]  # gaps 2 ... 256 (the cap), 256
    assert f.counters["guard_replans_skipped"] == 800 - len(tried)
    assert f.counters["stalled"] == 800
    f.fail, f.t, f.guard_retry_at = False, 806, 0
    engine._replan_after_guard(f, [1])
    assert f.guard_fails == 0


def test_skip_replan_leaves_what_a_failed_replan_of_every_mover_leaves():
    """On a real fleet whose replan of every mover fails (robot 0 bound for robot 1's
    parked cell), `Fleet.skip_replan` leaves the same plans, changed set and RNG."""
    import copy

    from vah.methods.base import IDLE, WAIT
    from vah.runner.run import rng_for
    from vah.runner.scenario import get_layout, get_scenario, new_fleet

    sc = get_scenario(get_layout(None, 6), 6)
    f = new_fleet(sc, 5, rng_for(0, 3))
    f.robots[1].purpose = IDLE
    f.robots[1].plan = Trajectory.wait(f.t, f.robots[1].pos)  # parked for good
    f.robots[2].purpose = WAIT  # nothing to reach: the replan sets it waiting
    f.robots[0].targets = (f.robots[1].pos,)
    movers = [i for i, r in enumerate(f.robots) if r.purpose != IDLE]
    g = copy.deepcopy(f)
    with pytest.raises(PlanFailure):
        f.replan(movers, max_orders=2)
    g.skip_replan(movers)
    assert [r.plan for r in f.robots] == [r.plan for r in g.robots]
    assert f.step.changed == g.step.changed == {2}
    assert f.rng.integers(1 << 30) == g.rng.integers(1 << 30)


def test_resting_a_waiting_robot_keeps_its_trajectory_object():
    """`Fleet.set_target` to rest a robot already waiting on its cell keeps the
    trajectory object (the table and the records' memos see no change; the trace still
    records the wait); one with moves left, or ending elsewhere, gets a new wait."""
    from vah.methods.base import IDLE, WAIT
    from vah.runner.run import rng_for
    from vah.runner.scenario import get_layout, get_scenario, new_fleet

    sc = get_scenario(get_layout(None, 6), 6)
    f = new_fleet(sc, 5, rng_for(0, 3))
    r0, r1, r2 = f.robots[:3]
    r0.plan = old = Trajectory(2, (r0.pos,) * 2)  # waited on its cell since t = 3
    nb = min(f.grid.neighbours[r1.pos])
    r1.plan = Trajectory(f.t, (r1.pos, nb, r1.pos))  # back on its cell, moves left
    r2.plan = Trajectory(1, (r2.pos, r2.pos + 1))  # ended on another cell
    f.step.changed = set()
    for i, purpose in ((0, IDLE), (1, WAIT), (2, IDLE)):
        f.set_target(i, purpose)
    assert r0.plan is old
    assert r1.plan == Trajectory.wait(f.t, r1.pos)
    assert r2.plan == Trajectory.wait(f.t, r2.pos)
    assert all(r.planned_for == () and r.targets == () for r in (r0, r1, r2))
    assert f.step.changed == {0, 1, 2}


@pytest.mark.parametrize(
    "layout,robots,seed,category",
    [(None, 12, 2, "mixed"), ("warehouse-10-20-10-2-1.map", 60, 1, "mixed")],
)
def test_local_replans_screen_in_c_is_the_python_loop(
    maps_dir, monkeypatch, layout, robots, seed, category
):
    """`_dump.screen` (`VAH._concerned`'s loop over the movers, compiled) leaves the
    same movers to replan as the Python loop, at every scan of a local-replans run; the
    run meets every code (targets changed or the plan meets a seen cell; the trusted
    plan does; the route bound is below the moves left)."""
    import vah.methods.vah as vah_mod
    from vah.runner import RunConfig, run

    nat = vah_mod._dump
    if nat is None:
        pytest.skip("vah.verification._dump is not built")
    codes: collections.Counter = collections.Counter()

    class Spy:
        def __getattr__(self, name):
            return getattr(nat, name)

        def screen(self, *args):
            got = nat.screen(*args)
            codes.update(got[0])
            return got

    orig = vah_mod.VAH._concerned

    def both(self, fleet, movers, seen):
        monkeypatch.setattr(vah_mod, "_dump", None)
        want = orig(self, fleet, movers, seen)
        monkeypatch.setattr(vah_mod, "_dump", Spy())
        got = orig(self, fleet, movers, seen)
        assert got == want
        return got

    monkeypatch.setattr(vah_mod.VAH, "_concerned", both)
    monkeypatch.setattr(vah_mod, "_dump", Spy())
    path = str(maps_dir / layout) if layout else None
    cfg = RunConfig(
        layout=path, robots=robots, seed=seed, category=category, method="vah", replans="local"
    )
    assert run(cfg).status == "ok"
    assert codes[1] and (codes[2] or codes[3]) and codes[4] and codes[0], codes


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_screen_codes_are_the_python_tests(data):
    """`_dump.screen` against the Python it stands in for, on random robots: the code
    says whether targets changed, the plan from t (its cells from t - t0, the last one
    after) passes a seen cell, the trusted plan does, and whether `_via_bound` is below
    the moves left (``plan.suffix(t).moves()``)."""
    from array import array
    from types import SimpleNamespace

    import vah.methods.vah as vah_mod

    nat = vah_mod._dump
    if nat is None:
        pytest.skip("vah.verification._dump is not built")
    n = 12
    cell = st.integers(0, n - 1)
    dist = st.one_of(st.integers(0, 4), st.just(INF))
    maps = [
        array("i", data.draw(st.lists(dist, min_size=n, max_size=n)))
        for _ in range(data.draw(st.integers(0, 3)))
    ]
    t = data.draw(st.integers(0, 8))
    seen = frozenset(data.draw(st.sets(cell, max_size=3)))
    plan = st.builds(
        Trajectory, st.integers(0, 8), st.lists(cell, min_size=1, max_size=8).map(tuple)
    )
    robots = []
    for _ in range(data.draw(st.integers(1, 6))):
        targets = tuple(data.draw(st.lists(cell, max_size=3)))
        same = data.draw(st.booleans())
        robots.append(
            SimpleNamespace(
                pos=data.draw(cell), targets=targets, plan=data.draw(plan),
                planned_for=targets if same else (*targets, 0),
            )
        )  # fmt: skip
    trusted = data.draw(st.none() | st.lists(plan, min_size=len(robots), max_size=len(robots)))
    movers = data.draw(st.lists(st.integers(0, len(robots) - 1), max_size=8))
    static = {
        b: array("i", data.draw(st.lists(st.integers(0, 4), min_size=n, max_size=n)))
        for r in robots
        for b in r.targets
    }

    class G:
        def static_map(self, b):
            return static[b]

    codes, moves = nat.screen(robots, movers, t, seen, trusted, maps, static, n)
    for k, i in enumerate(movers):
        r = robots[i]
        passes = not seen.isdisjoint(r.plan.suffix(t).cells)
        if r.planned_for != r.targets or passes:
            assert codes[k] == 1
            continue
        lazy = trusted is not None and not seen.isdisjoint(trusted[i].suffix(t).cells)
        left = r.plan.suffix(t).moves()
        below = bool(maps) and vah_mod._via_bound(G(), r.pos, r.targets, maps) < left
        assert moves[k] == left
        assert codes[k] == (2 + below if lazy else 4 if below else 0)
