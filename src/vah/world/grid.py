"""The warehouse grid G and its free cells F (paper, Problem Formulation / Environment).

Cells are addressed by integer ids ``y * width + x`` on every hot path; ``Cell``
(x, y) tuples are for people and files. (0, 0) is the upper-left corner, x the
column, as in the MovingAI ``.map`` format.
"""

from __future__ import annotations

from array import array
from collections import OrderedDict, deque
from collections.abc import Iterable
from heapq import heappop, heappush
from operator import itemgetter
from pathlib import Path
from typing import Any

from vah import native
from vah.errors import LayoutError, short_repr
from vah.files import limit, read_text

Cell = tuple[int, int]

# The compiled BFS (``_grid.c``): the same maps (a BFS distance is unique; tested), as
# int32 bytes; None runs scipy's BFS and the Python one.
_native: Any = native.load("vah.world._grid")
INF = 1 << 30  # fits int32: distance maps are int32 arrays
_INF_BYTES = array("i", [INF]).tobytes()
MAP_CELLS = 96_000_000  # int32 entries in the distance cache (384 MB), at least MAP_FLOOR maps
MAP_FLOOR = 16
STATIC_CELLS = 48_000_000  # int32 entries of the wall-free maps (`Grid.static_map`, 192 MB)
CSGRAPH_FROM = 2_000  # grids of this many cells or more use scipy's BFS
DERIVE_DIFF = 32  # a missing map is repaired from a cached one whose walls differ by <= this
DERIVE_SHARE = 80  # ... or by <= 1/80 of the grid's cells on large grids (a BFS costs more there)
CANON_WALLS = 256  # walls objects `Grid.canonical` remembers (then it starts again)
DERIVE_LOOK = 8  # how many of a goal's newest cached maps a miss compares against
DIFFER_PAIRS = 8192  # (cached walls, asked walls) pairs whose difference `_derive` keeps
CELLS_KEPT = 1024  # walls objects whose cells `Grid._cells32` keeps as int32 bytes
DERIVE_BUDGET = 600  # cell updates a repair may take before a full BFS is cheaper
DERIVE_NATIVE = 16  # ... or 1/16 of the grid's cells in the compiled repair (on 321 x 123
# an update there costs about 8 BFS visits, and the compiled BFS is no cheaper than that)

FREE_CHARS = frozenset(".GS")
BLOCKED_CHARS = frozenset("@OTW")


class Grid:
    """A static occupancy grid G_true with precomputed 4-neighbour lists.

    ``neighbours[c]`` lists the free 4-neighbours of free cell ``c`` in a fixed
    order (up, left, right, down), so every search that walks it is deterministic.
    """

    __slots__ = (
        "width",
        "height",
        "blocked",
        "neighbours",
        "name",
        "_dist_cache",
        "_by_goal",
        "_csr",
        "_walled",
        "_static",
        "_canon_id",
        "_canon",
        "_differ",
        "_cells",
        "_inf",
    )

    def __init__(
        self, width: int, height: int, blocked: Iterable[bool], name: str = "grid"
    ) -> None:
        self.width = width
        self.height = height
        self.name = name
        self.blocked = bytes(1 if b else 0 for b in blocked)
        if len(self.blocked) != width * height:
            raise LayoutError(
                f"{name}: {len(self.blocked)} cells given for a {width} x {height} grid"
            )
        nb: list[tuple[int, ...]] = []
        bl = self.blocked
        for c in range(width * height):
            if bl[c]:
                nb.append(())
                continue
            x, y = c % width, c // width
            out = []
            if y > 0 and not bl[c - width]:
                out.append(c - width)
            if x > 0 and not bl[c - 1]:
                out.append(c - 1)
            if x < width - 1 and not bl[c + 1]:
                out.append(c + 1)
            if y < height - 1 and not bl[c + width]:
                out.append(c + width)
            nb.append(tuple(out))
        self.neighbours: tuple[tuple[int, ...], ...] = tuple(nb)
        self._dist_cache: OrderedDict = OrderedDict()
        # goal -> the walls of its cached maps (newest last): a miss derives its map from
        # the nearest of them when the walls differ by a few cells
        self._by_goal: dict[int, list[frozenset[int]]] = {}
        # walls -> the first equal walls object asked for (and id -> (object, that one)):
        # the cache's keys then match by identity. An equal but distinct frozenset
        # (callers build X_t | known_real, walls | seen anew) costs an element-by-element
        # comparison per lookup, about 15 us for 800 walls
        self._canon: dict[frozenset[int], frozenset[int]] = {}
        self._canon_id: dict[int, tuple[frozenset[int], frozenset[int]]] = {}
        # (id(a), id(b)) -> (a, b, |a ^ b| or a lower bound, exact?): `_derive` compares
        # a new walls set with the same cached ones for every goal it is asked for
        # (a robot parks: one new set, hundreds of goals). The entry keeps a and b
        # alive, so their ids stay theirs while it exists
        self._differ: dict[tuple[int, int], tuple] = {}
        # id(walls) -> (walls, its cells as sorted int32 bytes): what the compiled repair
        # and differ read, made once per walls object, not a set iteration per call
        self._cells: dict[int, tuple[frozenset[int], bytes]] = {}
        self._csr = None  # the 4-neighbour graph for scipy, built on first use
        # (walls, into, out) -> graph: one planner call asks a map per waypoint with the
        # same walls, a claim check one per robot
        self._walled: OrderedDict = OrderedDict()
        self._static: OrderedDict = OrderedDict()  # goal -> wall-free int32 map
        self._inf: array | None = None  # a map that is INF everywhere (`_bfs` copies it)

    # -- addressing -----------------------------------------------------------
    @property
    def size(self) -> int:
        return self.width * self.height

    def id(self, cell: Cell) -> int:
        return cell[1] * self.width + cell[0]

    def cell(self, cid: int) -> Cell:
        return (cid % self.width, cid // self.width)

    def in_bounds(self, cell: Cell) -> bool:
        return 0 <= cell[0] < self.width and 0 <= cell[1] < self.height

    def is_free(self, cell: Cell) -> bool:
        return self.in_bounds(cell) and not self.blocked[self.id(cell)]

    def free_ids(self) -> list[int]:
        return [c for c in range(self.size) if not self.blocked[c]]

    def blocked_cells(self) -> list[Cell]:
        return [self.cell(c) for c in range(self.size) if self.blocked[c]]

    # -- distances ---------------------------------------------------------------
    def distances(self, goal: int, walls: frozenset[int] = frozenset()) -> array:
        """Exact BFS distance from every cell to ``goal`` in F minus ``walls`` (cached).

        Used as the planner's consistent heuristic and as the geometric A* distance
        d_i(u) of the stand-off machinery. Unreachable cells get ``INF``. The grid is
        undirected, so this is also the distance *from* ``goal`` to every cell.

        A map is an int32 ``array('i')`` of ``size`` cells, read only (the compiled
        search reads it in place; copying or repairing one is a memcpy and integer
        work, with no int object per cell). One LRU of about ``MAP_CELLS`` cells
        (384 MB, whatever the grid) holds them; a miss is repaired from a cached map
        of the same goal whose walls differ by a few cells (`_derive`), else a BFS.
        """
        if walls:
            walls = self.canonical(walls)
        key = (goal, walls)
        cache = self._dist_cache
        hit = cache.get(key)
        if hit is not None:
            cache.move_to_end(key)
            return hit
        dist = self._derive(goal, walls)
        if dist is None:
            dist = self._bfs(goal, walls)
        cache[key] = dist
        self._by_goal.setdefault(goal, []).append(walls)
        if len(cache) > _max_maps(self.size):
            _unlist(self._by_goal, cache.popitem(last=False)[0])
        return dist

    def canonical(self, walls: frozenset[int]) -> frozenset[int]:
        """The walls object the distance cache keys ``walls``' content by: the first equal
        one asked (the cache is then matched by identity, not element by element)."""
        got = self._canon_id.get(id(walls))
        if got is not None and got[0] is walls:
            return got[1]
        canon = self._canon
        c = canon.get(walls)
        if c is None:
            if len(canon) >= CANON_WALLS:
                canon.clear()
            c = canon[walls] = walls
        ids = self._canon_id
        if len(ids) >= CANON_WALLS:
            ids.clear()
        ids[id(walls)] = (walls, c)  # (the entry keeps walls alive: its id stays its own)
        return c

    def static_map(self, goal: int) -> array:
        """``distances(goal)`` (no walls) for point lookups: lower bounds of routes
        (`vah.methods.base.wall_free_legs`), asked for every robot's targets each step.
        Kept apart from the walled maps, so a fleet's hundreds of stations do not evict
        them (a lookup then never costs a BFS); bounded by ``STATIC_CELLS`` (least
        recently used out)."""
        st = self._static
        m = st.get(goal)
        if m is not None:
            st.move_to_end(goal)
            return m
        m = self._dist_cache.get((goal, frozenset()))
        if m is None:
            m = self._bfs(goal, frozenset())
        st[goal] = m
        if len(st) > max(64, STATIC_CELLS // max(1, self.size)):
            st.popitem(last=False)
        return m

    def _cells32(self, walls: frozenset[int]) -> bytes:
        """``walls``' cells as sorted int32 bytes, kept per walls object."""
        got = self._cells.get(id(walls))
        if got is not None and got[0] is walls:
            return got[1]
        nat = _native
        out = nat.cells32(walls) if nat is not None else array("i", sorted(walls)).tobytes()
        if len(self._cells) >= CELLS_KEPT:
            self._cells.clear()
        self._cells[id(walls)] = (walls, out)  # (the entry keeps walls alive: its id stays its own)
        return out

    def _derive(self, goal: int, walls: frozenset[int]) -> array | None:
        """The exact BFS map of (goal, walls) repaired from a copy of a cached map of the
        same goal whose walls differ by a few cells (X_t shrinks, robots park and
        leave), or None when there is none or the repair touches too many cells (then
        a full BFS is cheaper). Added walls: the cells whose every shortest path met
        one are found in order of distance and re-settled from their intact
        neighbours; freed cells: a wave of improvements from them. Both are exact
        (tested against the BFS)."""
        if self.blocked[goal] or goal in walls:
            return None
        best: frozenset[int] | None = None
        bd = max(DERIVE_DIFF, self.size // DERIVE_SHARE) + 1
        nw = len(walls)
        differ = _native.differ if _native is not None else None
        known = self._differ
        if len(known) > DIFFER_PAIRS:
            known.clear()
        iw = id(walls)
        for w in reversed(self._by_goal.get(goal, [])[-DERIVE_LOOK:]):
            if abs(len(w) - nw) >= bd or goal in w:  # (a walled goal's map is all INF)
                continue
            key = (id(w), iw)
            got = known.get(key)
            if got is not None and got[0] is w and got[1] is walls and (got[3] or got[2] >= bd):
                dd = got[2]  # exact, or at least bd: no new count
            elif differ is not None:
                dd = differ(self._cells32(w), self._cells32(walls), bd)
                known[key] = (w, walls, dd, dd < bd)  # (bd: a lower bound only)
            else:
                dd = len(w ^ walls)
                known[key] = (w, walls, dd, True)
            if dd < bd:
                best, bd = w, dd
        if best is None:
            return None
        d = self._dist_cache[(goal, best)][:]  # (an array's copy: one memcpy)
        nb = self.neighbours
        if _native is not None:  # the same repair in C, where a cell update costs less
            cap = max(DERIVE_BUDGET, self.size // DERIVE_NATIVE)
            old, new = self._cells32(best), self._cells32(walls)
            return d if _native.repair(nb, self.size, d, goal, old, new, cap) else None
        budget = DERIVE_BUDGET
        added = walls - best
        if added:  # first to the walls best | added, then free what walls lacks
            budget = _add_walls(d, nb, added, best | added, budget)
            if budget < 0:
                return None
        freed = best - walls
        if freed and _free_cells(d, nb, freed, walls, budget) < 0:
            return None
        return d

    def distance(self, a: int, b: int, walls: frozenset[int] = frozenset()) -> int:
        """``distances(b, walls)[a]`` without a BFS map for these walls: the walls of a
        fleet change every step (X_t shrinks, robots park), so such a map is rarely
        reused. An A* from a to b guided by the wall-free map of b (`static_map`, exact
        without walls, hence consistent) gives the same exact length; usually the
        downhill walk on that map meets no wall and no search is needed at all."""
        d0 = self.static_map(b)
        if d0[a] >= INF or not walls:
            return d0[a]
        if a in walls or b in walls:
            return INF
        nb = self.neighbours
        if _native is not None:  # the walk and the search in C (a length: any tie order gives it)
            return _native.point(nb, self.size, a, b, walls, d0)
        c = a
        while c != b:  # downhill on the wall-free map: exact if it never meets a wall
            dc = d0[c] - 1
            for x in nb[c]:
                if d0[x] == dc and x not in walls:
                    c = x
                    break
            else:
                break
        if c == b:
            return d0[a]
        gs = {a: 0}
        q = [(d0[a], 0, a)]
        while q:
            f, ng, x = heappop(q)
            if x == b:
                return f
            gx = -ng
            if gx > gs[x]:
                continue
            gn = gx + 1
            for y in nb[x]:
                if y in walls or gs.get(y, INF) <= gn:
                    continue
                gs[y] = gn
                heappush(q, (gn + d0[y], -gn, y))
        return INF

    def distance_rows(
        self,
        roots: list[int],
        cols: list[int],
        walls: frozenset[int] = frozenset(),
        walls_at: str = "roots",
    ):
        """Distances from every root to every cell of ``cols`` on paths that enter no
        wall (an int64 array, ``INF`` where unreachable).

        ``walls_at`` says which end may itself be a wall: ``"roots"`` (a root on a wall
        leaves it, the same as ``distances(root, walls - {root})``: a shortest path never
        comes back through its start) or ``"cols"`` (a wall cell of ``cols`` is reached
        as the path's last cell: one step from its nearest open neighbour). Each root's
        row comes from its hot distance map when there is one. On grids of
        ``CSGRAPH_FROM`` cells or more the others come from one compiled BFS per root on
        the 4-neighbour graph without the edges into the walls (``"roots"``: a walled
        root still leaves) or out of them (``"cols"``: a walled col is entered last),
        read at ``cols`` and not cached: with a fleet's walls changing every step (robots
        park) these maps were almost never asked again, and as hot lists they evicted
        the planner's maps (an int32 row, no list, no repair: 1.4-4x cheaper)."""
        import numpy as np

        if not roots or not cols:
            return np.full((len(roots), len(cols)), INF, dtype=np.int64)
        if self.size >= CSGRAPH_FROM:
            return self._rows_compiled(roots, cols, walls, walls_at == "roots")
        rows: list[list[int]] = []
        blocked, nb, dist = self.blocked, self.neighbours, self.distances
        at_roots = walls_at == "roots"
        pick = itemgetter(*cols) if len(cols) > 1 else lambda d: (d[cols[0]],)
        # a walled col: one step from its nearest neighbour (its own entry, a wall's, is INF)
        wall_nb = [] if at_roots else [(k, nb[c]) for k, c in enumerate(cols) if c in walls]
        for r in roots:
            if blocked[r]:
                rows.append([INF] * len(cols))
            elif at_roots:
                rows.append(list(pick(dist(r, walls - {r} if r in walls else walls))))
            elif r in walls:  # a walled root is never left
                rows.append([0 if c == r else INF for c in cols])
            else:
                d = dist(r, walls)
                row = list(pick(d))
                for k, xs in wall_nb:
                    m = INF
                    for x in xs:
                        if d[x] < m:
                            m = d[x]
                    if m < INF:
                        row[k] = m + 1
                rows.append(row)
        return np.array(rows, dtype=np.int64)

    def _rows_compiled(
        self, roots: list[int], cols: list[int], walls: frozenset[int], at_roots: bool
    ):
        """`distance_rows` on a large grid (its docstring): hot maps, else compiled BFS."""
        import numpy as np

        if walls:
            walls = self.canonical(walls)

        if _native is not None:  # the same BFS in C, read at cols (no walled graph)
            graph = None
            c32 = np.asarray(cols, dtype=np.int32)
        else:
            graph = self._walled_graph(walls, into=at_roots, out=not at_roots)
        cidx = np.asarray(cols, dtype=np.int64)
        out = np.empty((len(roots), len(cols)), dtype=np.int64)
        blocked, hot = self.blocked, self._dist_cache
        # a hot map is distances(r, walls): the row itself for an open root, unless a
        # walled col must be entered last (the map has INF there)
        use_hot = at_roots or walls.isdisjoint(cols)
        for k, r in enumerate(roots):
            if blocked[r]:
                out[k] = INF
                continue
            d = hot.get((r, walls)) if use_hot and r not in walls else None
            if d is not None:
                out[k] = np.frombuffer(d, dtype=np.int32)[cidx]
            elif graph is None:
                row = _native.bfs_at(self.neighbours, self.size, r, walls, at_roots, c32)
                out[k] = np.frombuffer(row, dtype=np.int64)
            else:
                out[k] = _bfs_depths(graph, r)[cidx]
        return out

    def _graph(self):
        if self._csr is None:
            import numpy as np
            from scipy.sparse import csr_matrix

            rows = [c for c in range(self.size) for _ in self.neighbours[c]]
            cols = [x for c in range(self.size) for x in self.neighbours[c]]
            self._csr = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(self.size, self.size))
        return self._csr

    def _walled_graph(self, walls, into: bool, out: bool):
        """The 4-neighbour graph without the edges into (``into``) and / or out of
        (``out``) the cells of ``walls``; the shared graph itself when there are none."""
        import numpy as np

        graph = self._graph()
        if not walls:
            return graph
        key = (walls if isinstance(walls, frozenset) else frozenset(walls), into, out)
        hit = self._walled.get(key)
        if hit is not None:
            self._walled.move_to_end(key)
            return hit
        graph = graph.copy()
        w = np.zeros(self.size, dtype=bool)
        w[np.fromiter(walls, dtype=np.int64, count=len(walls))] = True
        drop = np.zeros(len(graph.data), dtype=bool)
        if into:
            drop |= w[graph.indices]
        if out:
            drop |= w[np.repeat(np.arange(self.size), np.diff(graph.indptr))]
        graph.data[drop] = 0.0
        graph.eliminate_zeros()
        self._walled[key] = graph
        if len(self._walled) > 4:
            self._walled.popitem(last=False)
        return graph

    def _bfs(self, goal: int, walls: frozenset[int]) -> array:
        """The BFS map as an int32 array: compiled, else scipy's (large grids) or
        Python's."""
        if self._inf is None:
            self._inf = array("i", _INF_BYTES * self.size)
        if self.blocked[goal] or goal in walls:
            return self._inf[:]
        if _native is not None:  # written into a copy of the INF map (one pass, no bytes)
            out = self._inf[:]
            _native.bfs_into(self.neighbours, self.size, goal, walls, out)
            return out
        out = array("i")
        if self.size >= CSGRAPH_FROM:
            out.frombytes(self._bfs_array(goal, walls).astype("int32", copy=False).tobytes())
        else:
            return array("i", self._bfs_python(goal, walls))
        return out

    def _bfs_csgraph(self, goal: int, walls: frozenset[int]) -> list[int]:
        """scipy's compiled BFS on the 4-neighbour graph (`_bfs_array`) as a list."""
        if self.blocked[goal] or goal in walls:
            return [INF] * self.size
        return self._bfs_array(goal, walls).tolist()

    def _bfs_array(self, goal: int, walls: frozenset[int]) -> Any:
        """BFS distances as an int32 array (`_bfs_depths`): on 161 x 63 with 100 walls
        about 1.5x faster than scipy's unweighted ``shortest_path`` (a Dijkstra) and
        2.5x the pure-Python loop (benchmarks/bench_planner_core.py)."""
        graph = self._walled_graph(walls, into=True, out=True)  # no edge into or out of a wall
        return _bfs_depths(graph, goal)

    def _bfs_python(self, goal: int, walls: frozenset[int]) -> list[int]:
        dist = [INF] * self.size
        dist[goal] = 0
        q = deque([goal])
        nb = self.neighbours
        pop, push = q.popleft, q.append
        if walls:
            while q:
                c = pop()
                d = dist[c] + 1
                for n in nb[c]:
                    if dist[n] == INF and n not in walls:
                        dist[n] = d
                        push(n)
        else:
            while q:
                c = pop()
                d = dist[c] + 1
                for n in nb[c]:
                    if dist[n] == INF:
                        dist[n] = d
                        push(n)
        return dist

    def component(self, start: int, walls: frozenset[int] = frozenset()) -> set[int]:
        """Cells 4-connected to ``start`` in F minus ``walls``."""
        import numpy as np

        d = np.frombuffer(self.distances(start, walls), dtype=np.int32)
        return set(np.flatnonzero(d < INF).tolist())


def _unlist(by_goal: dict[int, list[frozenset[int]]], key: tuple[int, frozenset[int]]) -> None:
    """Drop ``key``'s walls from its goal's list (`Grid._by_goal`)."""
    ws = by_goal[key[0]]
    ws.remove(key[1])
    if not ws:
        del by_goal[key[0]]


def _max_maps(size: int) -> int:
    """How many maps the distance cache of a grid of ``size`` cells holds."""
    return max(MAP_FLOOR, MAP_CELLS // max(1, size))


def _bfs_depths(graph: Any, root: int) -> Any:
    """Unweighted distances from ``root`` along the edges of a scipy graph, an int32
    array (``INF`` where unreached). scipy's compiled breadth-first order lists the
    reached nodes level by level, and the parents of consecutive nodes appear in
    nondecreasing order: the level after the one ending at position e is the run of
    nodes whose parents lie before e, so with f[x] the number of parents at positions
    <= x (one ``bincount``) it ends at f[e - 1] + 1 (a few hundred levels: one lookup
    each; the per-level bisection of a list was 1.7x slower overall, pointer doubling
    over the whole array slower still)."""
    import numpy as np
    from scipy.sparse.csgraph import breadth_first_order

    order, pred = breadth_first_order(graph, root, directed=True, return_predecessors=True)
    n = graph.shape[0]
    reached = len(order)
    pos = np.empty(n, dtype=np.int32)
    pos[order] = np.arange(reached, dtype=np.int32)
    parents = np.bincount(pos[pred[order[1:]]], minlength=reached).cumsum().item
    ends = [0, 1]  # level l is order[ends[l]:ends[l + 1]]; the root alone is level 0
    e = 1
    while e < reached:
        e = parents(e - 1) + 1
        ends.append(e)
    d = np.full(n, INF, dtype=np.int32)
    d[order] = np.repeat(np.arange(len(ends) - 1, dtype=np.int32), np.diff(ends))
    return d


def _add_walls(
    d: list[int],
    nb: tuple[tuple[int, ...], ...],
    added: frozenset[int],
    walls: frozenset[int],
    budget: int,
) -> int:
    """Make ``d`` (exact for ``walls - added``) exact for ``walls``: distances only
    grow. A cell loses its distance when no neighbour one step nearer the goal keeps
    its own; checking cells in increasing order of the old distance finds them all
    (their candidate parents are settled first). They are then re-settled from their
    intact neighbours by a Dijkstra wave. Returns the budget left (< 0: gave up)."""
    lost: set[int] = set()
    heap: list[tuple[int, int]] = []
    for a in added:
        da = d[a]
        if da >= INF:
            continue
        lost.add(a)
        for m in nb[a]:
            if d[m] == da + 1:
                heappush(heap, (da + 1, m))
    done: set[int] = set()
    while heap:
        dm, m = heappop(heap)
        if m in done or m in lost:
            continue
        done.add(m)
        up = dm - 1
        for p in nb[m]:
            if d[p] == up and p not in lost:
                break
        else:
            lost.add(m)
            budget -= 1
            if budget < 0:
                return budget
            for c in nb[m]:
                if d[c] == dm + 1:
                    heappush(heap, (dm + 1, c))
    for c in lost:
        d[c] = INF
    _settle_from_neighbours(d, nb, lost, walls, heap)
    return _wave(d, nb, heap, walls, budget)


def _free_cells(
    d: list[int],
    nb: tuple[tuple[int, ...], ...],
    freed: frozenset[int],
    walls: frozenset[int],
    budget: int,
) -> int:
    """Make ``d`` (exact for ``walls | freed``) exact for ``walls``: distances only
    shrink, by a Dijkstra wave of improvements from the freed cells. Returns the
    budget left (< 0: gave up)."""
    heap: list[tuple[int, int]] = []
    _settle_from_neighbours(d, nb, freed, walls, heap)
    return _wave(d, nb, heap, walls, budget)


def _settle_from_neighbours(
    d: list[int],
    nb: tuple[tuple[int, ...], ...],
    cells: set[int] | frozenset[int],
    walls: frozenset[int],
    heap: list[tuple[int, int]],
) -> None:
    """Give each cell of ``cells`` outside ``walls`` one more than its best neighbour off
    the walls (walls are INF already, unless just lost; a blocked cell has no
    neighbours and stays INF) and push it on ``heap`` for the wave."""
    for c in cells:
        if c in walls:
            continue
        best = INF
        for p in nb[c]:
            dp = d[p]
            if dp < best and p not in walls:
                best = dp
        if best < INF:
            d[c] = best + 1
            heappush(heap, (best + 1, c))


def _wave(
    d: list[int],
    nb: tuple[tuple[int, ...], ...],
    heap: list[tuple[int, int]],
    walls: frozenset[int],
    budget: int,
) -> int:
    """Propagate the tentative distances in ``heap`` (Dijkstra with unit steps) to
    every cell they improve, never into ``walls``."""
    while heap:
        dc, c = heappop(heap)
        if dc > d[c]:
            continue
        dn = dc + 1
        for m in nb[c]:
            if dn < d[m] and m not in walls:
                d[m] = dn
                heappush(heap, (dn, m))
                budget -= 1
                if budget < 0:
                    return budget
    return budget


def read_map(path: str | Path) -> Grid:
    """Read a MovingAI ``.map`` file: four header lines, then H rows of W characters.

    ``.``/``G``/``S`` are free, ``@``/``O``/``T``/``W`` blocked; CRLF is tolerated and
    no border is stripped. Every defect is reported with the file, line and cell.
    """
    path = Path(path)
    # a regular file of bounded size only (a FIFO or /dev/zero would never end)
    text = read_text(path, "map file", LayoutError)
    return parse_map(text, str(path))


def parse_map(text: str, name: str = "<map>") -> Grid:
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        parts = lines[i].split()
        if len(parts) != 2 or parts[0].lower() not in ("type", "height", "width"):
            raise LayoutError(
                f"{name}:{i + 1}: expected a header line 'type|height|width VALUE' or 'map', got "
                f"{lines[i]!r}"
            )
        header[parts[0].lower()] = parts[1]
        i += 1
    if i == len(lines):
        raise LayoutError(f"{name}: no 'map' line ends the header")
    for key in ("height", "width"):
        if key not in header:
            raise LayoutError(f"{name}: header lacks '{key}'")
        v = header[key]
        # ASCII digits only: str.isdigit accepts '²', which int() does not
        if not (v.isascii() and v.isdigit() and len(v) <= 9 and int(v) > 0):
            raise LayoutError(
                f"{name}: header '{key}' must be a positive integer, got {short_repr(v)}"
            )
    w, h = int(header["width"]), int(header["height"])
    cap = limit("map_cells")
    if w * h > cap:
        raise LayoutError(
            f"{name}: a {w} x {h} map has {w * h:,} cells, over the limit of {cap:,} "
            "(raise it with VAH_MAX_MAP_CELLS)"
        )
    rows = lines[i + 1 :]
    first = i + 2  # 1-based line number of the first row
    if len(rows) != h:
        raise LayoutError(
            f"{name}: header says height {h} but {len(rows)} map rows follow (from line {first})"
        )
    blocked: list[bool] = []
    for y, row in enumerate(rows):
        if len(row) != w:
            raise LayoutError(
                f"{name}:{first + y}: row {y} has {len(row)} cells, header says width {w} (ragged "
                "rows)"
            )
        for x, ch in enumerate(row):
            if ch in FREE_CHARS:
                blocked.append(False)
            elif ch in BLOCKED_CHARS:
                blocked.append(True)
            else:
                raise LayoutError(
                    f"{name}:{first + y}: unknown character {ch!r} at cell ({x}, {y})"
                )
    return Grid(w, h, blocked, name=name)


def format_map(grid: Grid) -> str:
    rows = []
    for y in range(grid.height):
        rows.append(
            "".join("@" if grid.blocked[y * grid.width + x] else "." for x in range(grid.width))
        )
    return f"type octile\nheight {grid.height}\nwidth {grid.width}\nmap\n" + "\n".join(rows) + "\n"
