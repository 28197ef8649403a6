"""The planner core's fast paths equal their plain definitions (issue 12): distance maps
repaired from a cached one, the compiled BFS, and the reservation table."""

from __future__ import annotations

from array import array

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vah.world.grid as grid_mod
from vah.world.grid import INF, Grid


def _ref(g: Grid, goal: int, walls: frozenset[int]) -> array:
    """The plain BFS map (all INF when the goal itself is walled or blocked), as the
    int32 array `Grid.distances` gives."""
    if g.blocked[goal] or goal in walls:
        return array("i", [INF] * g.size)
    return array("i", g._bfs_python(goal, walls))


@st.composite
def _grid_and_walls(draw):
    w = draw(st.integers(2, 9))
    h = draw(st.integers(2, 9))
    blocked = draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h))
    g = Grid(w, h, [b and draw(st.booleans()) for b in blocked])  # about 1/4 blocked
    cells = list(range(w * h))
    goal = draw(st.sampled_from(cells))
    old = frozenset(draw(st.lists(st.sampled_from(cells), max_size=w * h // 2)))
    flip = frozenset(draw(st.lists(st.sampled_from(cells), max_size=6)))
    return g, goal, old, old ^ flip


@settings(max_examples=200, deadline=None)
@given(_grid_and_walls())
def test_a_map_derived_from_a_cached_one_is_the_bfs_map(case):
    """Walls that differ by a few cells (added, freed or both): the repaired map is
    exactly the pure-Python BFS map, and so is what `distances` returns; with the
    compiled repair (`_grid.repair`) and with the Python one."""
    g0, goal, old, new = case
    want = _ref(g0, goal, new)
    saved = grid_mod._native
    for compiled in (True, False) if saved is not None else (False,):
        grid_mod._native = saved if compiled else None
        try:
            g = Grid(g0.width, g0.height, g0.blocked)  # empty caches
            assert g.distances(goal, old) == _ref(g, goal, old)
            if g.blocked[goal] or goal in new or goal in old:
                assert g._derive(goal, new) is None  # nothing to repair from (or to repair)
            else:
                assert g._derive(goal, new) == want
            assert g.distances(goal, new) == want
        finally:
            grid_mod._native = saved


@pytest.mark.parametrize("compiled", [True, False])
@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 40), st.integers(0, 40))
def test_derived_maps_on_the_movingai_map(maps_dir, compiled, seed, nadd, nfree):
    """The same on warehouse-10-20-10-2-1 with ~100 walls, a chain of repairs (each map
    derived from the one before), large enough changes to exhaust the budget too."""
    import numpy as np

    from vah.world import read_map

    if compiled and grid_mod._native is None:
        pytest.skip("vah.world._grid is not built")
    saved = grid_mod._native
    grid_mod._native = saved if compiled else None
    try:
        g = read_map(maps_dir / "warehouse-10-20-10-2-1.map")
        rng = np.random.default_rng(seed)
        free = [int(c) for c in g.free_ids()]
        goal = free[int(rng.integers(len(free)))]
        walls = frozenset(int(c) for c in rng.choice(free, 100, replace=False)) - {goal}
        g.distances(goal, walls)
        for _ in range(3):
            k = min(nfree, len(walls))
            out = [int(c) for c in rng.choice(sorted(walls), k, replace=False)]
            inn = [int(c) for c in rng.choice(free, nadd, replace=False)]
            walls = (walls - frozenset(out) | frozenset(inn)) - {goal}
            want = array("i", g._bfs_python(goal, walls))
            got = g._derive(goal, walls)
            assert got is None or got == want
            assert g.distances(goal, walls) == want
    finally:
        grid_mod._native = saved


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([0, 5, 300]))
def test_compiled_bfs_array_is_the_python_bfs(maps_dir, seed, nwalls):
    """The pointer-doubling depths of scipy's breadth-first tree are the BFS distances."""
    import numpy as np

    from vah.world import read_map

    g = read_map(maps_dir / "warehouse-10-20-10-2-1.map")
    rng = np.random.default_rng(seed)
    free = g.free_ids()
    walls = frozenset(int(c) for c in rng.choice(free, nwalls, replace=False))
    goal = int(rng.choice(free))
    if goal in walls:
        assert g._bfs(goal, walls) == array("i", [INF] * g.size)
        return
    arr = g._bfs_array(goal, walls)
    assert arr.dtype == np.int32
    assert arr.tolist() == g._bfs_python(goal, walls)


def _compiled_bfs(nbr, n: int, goal: int, walls: frozenset[int]) -> array:
    """`_grid.bfs_into`'s map, written into an INF map as `Grid._bfs` does."""
    out = array("i", [INF] * n)
    assert grid_mod._native.bfs_into(nbr, n, goal, walls, out) is None
    return out


@pytest.mark.skipif(grid_mod._native is None, reason="vah.world._grid is not built")
@settings(max_examples=200, deadline=None)
@given(_grid_and_walls(), st.booleans())
def test_the_compiled_bfs_is_the_python_bfs(case, same_walls_object):
    """`vah.world._grid.bfs_into` (what `Grid._bfs` calls) writes the Python BFS map into
    an INF map, on any grid and walls; asked again with the same or an equal walls
    object (its walls bitmap is kept by identity) and after other walls, the answer
    stays right. It refuses a buffer that is not an int32 map of the grid's cells."""
    g, goal, old, new = case
    for walls in (old, new, old if same_walls_object else frozenset(old)):
        if g.blocked[goal] or goal in walls:
            continue
        got = _compiled_bfs(g.neighbours, g.size, goal, walls)
        assert got.tolist() == g._bfs_python(goal, walls)
        assert g._bfs(goal, walls) == got
    with pytest.raises(TypeError):
        grid_mod._native.bfs_into(g.neighbours, g.size, 0, frozenset(), array("i", [INF]))


@pytest.mark.skipif(grid_mod._native is None, reason="vah.world._grid is not built")
@settings(max_examples=100, deadline=None)
@given(st.integers(3, 40), st.data())
def test_the_compiled_bfs_reads_neighbour_lists_of_any_graph(n, data):
    """The BFS reads a row-major grid's moves as 4 bits per cell; on neighbour lists
    that are no such grid (any undirected graph) it reads the lists: both give the
    breadth-first distances of a plain BFS."""
    from collections import deque

    edges = data.draw(st.sets(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1))))
    nb: list[set[int]] = [set() for _ in range(n)]
    for a, b in edges:
        if a != b:
            nb[a].add(b)
            nb[b].add(a)
    nbr = tuple(tuple(sorted(x)) for x in nb)
    walls = frozenset(data.draw(st.sets(st.integers(0, n - 1), max_size=n // 3)))
    goal = data.draw(st.sampled_from([c for c in range(n) if c not in walls] or [0]))
    if goal in walls:
        return
    want = [INF] * n
    want[goal] = 0
    todo = deque([goal])
    while todo:
        c = todo.popleft()
        for x in nbr[c]:
            if want[x] == INF and x not in walls:
                want[x] = want[c] + 1
                todo.append(x)
    assert _compiled_bfs(nbr, n, goal, walls).tolist() == want


@pytest.mark.skipif(grid_mod._native is None, reason="vah.world._grid is not built")
def test_the_compiled_bfs_on_the_movingai_maps_and_two_grids_in_turn(maps_dir):
    """Two grids asked in turn (the CSR is rebuilt for each) on the large map's walls."""
    import random

    from vah.world import read_map

    rng = random.Random(3)
    grids = [
        read_map(maps_dir / f) for f in ("warehouse-10-20-10-2-1.map", "warehouse-20-40-10-2-1.map")
    ]
    for k in range(6):
        g = grids[k % 2]
        free = g.free_ids()
        walls = frozenset(rng.sample(free, 400))
        goal = rng.choice([c for c in free if c not in walls])
        got = _compiled_bfs(g.neighbours, g.size, goal, walls)
        assert got.tolist() == g._bfs_python(goal, walls)
        assert g._bfs(goal, walls) == got  # what Grid uses


def test_distance_maps_are_int32_arrays_the_compiled_search_reads(maps_dir):
    """Every map `Grid.distances` gives is an int32 array of the grid's cells (what the
    compiled search and repair read in place), from a BFS and from a repair alike."""
    import random

    from vah.world import read_map

    g = read_map(maps_dir / "warehouse-10-20-10-2-1.map")
    rng = random.Random(2)
    free = g.free_ids()
    goal = rng.choice(free)
    walls = frozenset(rng.sample(free, 50)) - {goal}
    for w in (walls, walls | {rng.choice(free)} - {goal}, frozenset()):
        d = g.distances(goal, w)
        assert isinstance(d, array) and d.typecode == "i" and d.itemsize == 4
        assert len(d) == g.size and d.tolist() == g._bfs_python(goal, w)


@pytest.mark.parametrize("compiled", [True, False])
def test_the_cache_index_names_exactly_the_cached_maps(maps_dir, compiled, monkeypatch):
    """Past the cache's bound the least recently used maps are evicted; the index by goal
    (`Grid._by_goal`, what a miss repairs from) names exactly the cached maps, and a map
    repaired after evictions, and one asked again after its eviction, is the BFS map."""
    import random

    from vah.world import read_map

    if compiled and grid_mod._native is None:
        pytest.skip("vah.world._grid is not built")
    if not compiled:
        monkeypatch.setattr(grid_mod, "_native", None)
    monkeypatch.setattr(grid_mod, "MAP_CELLS", 0)  # MAP_FLOOR maps
    g = read_map(maps_dir / "warehouse-20-40-10-2-1.map")
    rng = random.Random(6)  # (a change within both repairs' budgets)
    free = g.free_ids()
    goal = rng.choice(free)
    walls = frozenset(rng.sample(free, 300)) - {goal}
    g.distances(goal, walls)
    out = rng.sample(sorted(walls), 2)  # (within the Python repair's budget too)
    new = (walls - frozenset(out) | frozenset(rng.sample(free, 2))) - {goal}
    got = g._derive(goal, new)
    assert got is not None and got.tolist() == g._bfs_python(goal, new)
    assert g.distances(goal, new) == got
    for _ in range(grid_mod.MAP_FLOOR + 8):
        w = frozenset(rng.sample(free, 300))
        g.distances(rng.choice([c for c in free if c not in w and c != goal]), w)
    assert len(g._dist_cache) == grid_mod.MAP_FLOOR
    assert (goal, walls) not in g._dist_cache and goal not in g._by_goal  # evicted
    index: dict = {}
    for k in g._dist_cache:
        index.setdefault(k[0], []).append(k[1])
    assert {k: set(v) for k, v in g._by_goal.items()} == {k: set(v) for k, v in index.items()}
    assert sum(map(len, g._by_goal.values())) == len(g._dist_cache)
    assert g.distances(goal, walls).tolist() == g._bfs_python(goal, walls)  # a BFS again


@pytest.mark.skipif(grid_mod._native is None, reason="vah.world._grid is not built")
def test_the_compiled_repair_works_in_place_and_refuses_other_buffers(maps_dir):
    """`_grid.repair` repairs the int32 map it is given in place (True), says False when
    its budget runs out, and refuses a list or a map of another size or type."""
    import numpy as np

    from vah.world import read_map

    g = read_map(maps_dir / "warehouse-10-20-10-2-1.map")
    free = g.free_ids()
    goal, walls = free[0], frozenset(free[100:160])
    fewer = frozenset(free[100:150])
    base = g._bfs(goal, walls)
    d = base[:]
    assert grid_mod._native.repair(g.neighbours, g.size, d, goal, walls, fewer, 10_000) is True
    assert d.tolist() == g._bfs_python(goal, fewer) and base == g._bfs(goal, walls)
    d = base[:]
    assert grid_mod._native.repair(g.neighbours, g.size, d, goal, walls, fewer, 0) is False
    for bad in (base.tolist(), base[:-1], np.zeros(g.size, dtype=np.int64)):
        with pytest.raises((TypeError, ValueError)):
            grid_mod._native.repair(g.neighbours, g.size, bad, goal, walls, fewer, 600)


def _rows_scipy(g: Grid, roots, cols, walls, walls_at):
    """The reference: scipy's Dijkstra on the graph without the edges into (or out of)
    the walls, blocked ends INF."""
    import numpy as np
    from scipy.sparse.csgraph import shortest_path

    graph = g._walled_graph(walls, into=walls_at == "roots", out=walls_at != "roots")
    d = np.atleast_2d(shortest_path(graph, method="D", directed=True, indices=roots))
    d = d[:, cols]
    d[np.isinf(d)] = INF
    out = d.astype(np.int64)
    bad = np.frombuffer(g.blocked, dtype=np.uint8).astype(bool)
    out[:, bad[cols]] = INF
    out[bad[roots], :] = INF
    return out


@settings(max_examples=150, deadline=None)
@given(_grid_and_walls(), st.data(), st.sampled_from(["roots", "cols"]), st.booleans())
def test_distance_rows_equal_the_walled_graph_search(case, data, walls_at, compiled):
    """Rows from the cached maps, or (``compiled``: the path of large grids) from a
    BFS per root -- `_grid.bfs_at`, or scipy's on the walled graph -- equal a
    shortest-path search on that graph, for any ends: walled, blocked or repeated roots
    and cols."""
    g, _, walls, _ = case
    if compiled:
        saved = grid_mod._native
        old, grid_mod.CSGRAPH_FROM = grid_mod.CSGRAPH_FROM, 0
        try:
            for mod in (saved, None) if saved is not None else (None,):
                grid_mod._native = mod
                g = Grid(g.width, g.height, list(g.blocked))
                g.distances(0, walls)  # a hot map to be read for an open root 0
                _check_rows(g, walls, data, walls_at)
        finally:
            grid_mod.CSGRAPH_FROM = old
            grid_mod._native = saved
        return
    _check_rows(g, walls, data, walls_at)


def _check_rows(g, walls, data, walls_at):
    cells = st.sampled_from(range(g.size))
    roots = data.draw(st.lists(cells, min_size=1, max_size=6))
    cols = data.draw(st.lists(cells, min_size=1, max_size=12))
    got = g.distance_rows(roots, cols, walls, walls_at=walls_at)
    assert got.dtype.kind == "i" and got.shape == (len(roots), len(cols))
    assert got.tolist() == _rows_scipy(g, roots, cols, walls, walls_at).tolist()


_TG = Grid(5, 4, [False] * 20)


@st.composite
def _trajectory(draw):
    from vah.planning import Trajectory

    c = draw(st.integers(0, 19))
    cells = [c]
    for _ in range(draw(st.integers(0, 12))):
        c = draw(st.sampled_from((c, c, *_TG.neighbours[c])))  # waits are common
        cells.append(c)
    return Trajectory(draw(st.integers(0, 6)), tuple(cells)), draw(st.booleans())


_HW = frozenset({0, 5, 11})  # walls `held_with` is asked with


def _model_state(trs, n):
    """The table's state straight from its definition (module docstring)."""
    from collections import Counter

    vertex, edge, times = Counter(), Counter(), {}
    ff, lastv, held = [INF] * n, [-1] * n, {}
    for tr, hold in trs:
        for k, c in enumerate(tr.cells):
            t = tr.t0 + k
            vertex[t * n + c] += 1
            times.setdefault(c, set()).add(t)
            lastv[c] = max(lastv[c], t)
            if k and tr.cells[k - 1] != c:
                edge[((t - 1) * n + tr.cells[k - 1]) * n + c] += 1
        if hold:
            ff[tr.last] = min(ff[tr.last], tr.end)
            held[tr.last] = ff[tr.last]
    ends = [tr.end for tr, _ in trs]
    return (
        dict(vertex),
        dict(edge),
        {c: sorted(ts) for c, ts in times.items()},
        ff,
        lastv,
        held,
        max(ends, default=0),
    )


@pytest.mark.parametrize("compiled", [True, False])
@settings(max_examples=150, deadline=None)
@given(trs=st.lists(_trajectory(), min_size=1, max_size=10), data=st.data())
def test_reservation_table_equals_its_definition_after_any_reserve_release(compiled, trs, data):
    """Bulk (disjoint) and counted (overlapping) reserve / release keep the table equal
    to the one its definition gives for what is still reserved; `parked_at(t)` (kept
    between calls, by t and by how many holds t has) is always the cells held forever
    from t or earlier, whatever was reserved or released since it was last asked. With
    the compiled per-cell loops (`_sipp.reserve_cells` / `release_cells`) and with the
    Python ones (the compiled count maps are `_sipp.Counts`, the Python ones dicts)."""
    import vah.planning.reservations as res
    from vah.planning import ReservationTable

    if compiled and res._native is None:
        pytest.skip("vah.planning._sipp is not built")
    old = res._native
    res._native = old if compiled else None
    try:
        tab = ReservationTable(_TG.size)
        live: list[int] = []
        # the same t's each time: `parked_at` keeps an answer per t until a hold changes
        asked = data.draw(st.lists(st.integers(0, 20), min_size=1, max_size=4))
        for k, (tr, hold) in enumerate(trs):
            tab.reserve(tr, hold)
            live.append(k)
            if data.draw(st.booleans()):
                gone = live.pop(data.draw(st.integers(0, len(live) - 1)))
                tab.release(*trs[gone])
            want = _model_state([trs[i] for i in live], _TG.size)
            assert tab.state() == want
            # the counts above 1 that the compiled release relies on
            assert tab._multi_v == sum(v > 1 for v in tab.vertex.values()) == len(tab.shared)
            assert all(v > 1 for v in tab.shared.values())  # one occupant: no entry
            assert tab._multi_e == sum(v > 1 for v in tab.edge.values())
            held = want[5]
            # the sorted index of holds its answers are prefixes of
            assert tab._hold_h == sorted(tab._hold_h)
            assert sorted(zip(tab._hold_h, tab._hold_c, strict=True)) == sorted(
                (h, c) for c, h in held.items()
            )
            # and other t's too, answered by how many holds they have
            more = data.draw(st.lists(st.integers(0, 20), max_size=3))
            # walls | every held cell, kept per walls object until a hold changes
            assert tab.held_with(_HW) == _HW | held.keys()
            assert tab.copy().held_with(_HW) == _HW | held.keys()
            for t in asked + more:
                assert tab.parked_at(t) == frozenset(c for c, h in held.items() if h <= t)
                assert tab.copy().parked_at(t) == tab.parked_at(t)
    finally:
        res._native = old


def test_compiled_reserve_release_equal_the_python_loops():
    """The same reserve / release sequence through both loops: the compiled count maps
    (`_sipp.Counts`) hold what the Python loops' dicts hold (their key order is their
    slot order, which only a scan of the whole table sees), the same times lists, and
    the same KeyError for a state that was never reserved."""
    import random

    import vah.planning.reservations as res
    from vah.planning import ReservationTable, Trajectory

    if res._native is None:
        pytest.skip("vah.planning._sipp is not built")
    rng = random.Random(5)
    trs = []
    for _ in range(60):
        c = rng.choice(_TG.free_ids())
        cells = [c]
        for _ in range(rng.randint(0, 30)):
            c = rng.choice((c, *_TG.neighbours[c]))
            cells.append(c)
        trs.append((Trajectory(rng.randint(0, 10), tuple(cells)), rng.random() < 0.5))
    ops, live = [], []  # ("+", k) reserves trs[k], ("-", k) releases it
    for k in range(len(trs)):
        ops.append(("+", k))
        live.append(k)
        if rng.random() < 0.4:
            ops.append(("-", live.pop(rng.randrange(len(live)))))
    tabs = []
    old = res._native
    for mod in (old, None):
        res._native = mod
        try:
            tab = ReservationTable(_TG.size)
            for op, k in ops:
                (tab.reserve if op == "+" else tab.release)(*trs[k])
            with pytest.raises(KeyError, match="is not reserved"):
                tab.release(Trajectory(99, (trs[0][0].cells[0],)))
            tabs.append(tab)
        finally:
            res._native = old
    a, b = tabs
    assert a.state() == b.state()
    assert a.times == b.times
    assert type(a.edge) is res._native.Counts and type(b.edge) is dict
    for x, y in ((a.shared, b.shared), (a.edge, b.edge)):
        assert dict(x.items()) == y and x == y and len(x) == len(y)


@settings(max_examples=100, deadline=None)
@given(_grid_and_walls())
def test_the_static_map_is_the_wall_free_bfs_map(case):
    """`Grid.static_map` (the wall-free maps kept apart, int32) holds the same numbers
    as the plain BFS, a blocked goal's all INF, whether or not a cached map exists."""
    g, goal, _, _ = case
    want = _ref(g, goal, frozenset())
    assert g.static_map(goal) == want
    g._static.clear()
    g.distances(goal)  # now the cached map
    assert g.static_map(goal) == want


def test_static_maps_on_the_movingai_map_equal_the_bfs(maps_dir):
    from vah.world import read_map

    g = read_map(maps_dir / "warehouse-10-20-10-2-1.map")  # compiled BFS (csgraph)
    for goal in g.free_ids()[::1500] + [0]:
        assert g.static_map(goal) == _ref(g, goal, frozenset())


def test_the_compiled_planner_shares_its_int_objects():
    """Cells of a compiled search's trajectory and the times the compiled table reserves
    are shared int objects (`_sipp.new_int`), equal to plain ints; E's rows come from one
    shared list (`astar._ints`), equal to ``list(range(a, b))``, also past its end."""
    import vah.planning.astar as astar_mod
    from vah.planning import ReservationTable, plan_path

    assert astar_mod._ints(3, 9) == list(range(3, 9))
    far = len(astar_mod._INTS) + 10
    assert astar_mod._ints(far - 5, far) == list(range(far - 5, far))
    if astar_mod._native is None:
        pytest.skip("vah.planning._sipp is not built")
    nat = astar_mod._native
    assert nat.new_int(300) is nat.new_int(300) == 300
    assert nat.new_int(-4) == -4 and nat.new_int(1 << 40) == 1 << 40
    g = Grid(30, 20, [False] * 600)  # cell ids above 256: not CPython's cached ints
    tab = ReservationTable(g.size)
    a = plan_path(g, 0, 0, [599], tab)
    b = plan_path(g, 0, 300, [599], tab)
    assert a is not None and b is not None and a.cells == b.cells
    assert all(x is y for x, y in zip(a.cells, b.cells, strict=True))
    tab.reserve(b)
    assert tab.times[b.cells[-1]][-1] is nat.new_int(b.end)


def test_equal_walls_objects_share_one_cached_map():
    """`Grid.canonical`: a walls set equal to one asked before (a distinct object) keys
    the same cache entry and gets the same map object; another content its own; and the
    canonical table starting again never changes an answer."""
    g = Grid(6, 4, [False] * 24)
    a = frozenset({7, 8, 9})
    b = frozenset([9, 8, 7])
    assert a == b and a is not b
    m = g.distances(0, a)
    assert g.canonical(b) is a
    assert g.distances(0, b) is m
    assert list(m) == list(_ref(g, 0, a))
    c = frozenset({7, 8})
    assert g.canonical(c) is c and g.distances(0, c) is not m
    assert list(g.distances(0, c)) == list(_ref(g, 0, c))
    assert all(k[1] is a or k[1] is c or not k[1] for k in g._dist_cache)
    for k in range(grid_mod.CANON_WALLS + 5):  # past its bound: the table starts again
        g.canonical(frozenset({k % 24, (k + 1) % 24, 23}))
    assert list(g.distances(0, frozenset([9, 8, 7]))) == list(_ref(g, 0, a))
