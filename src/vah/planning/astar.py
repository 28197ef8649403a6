"""Safe-interval space-time A* over (cell, safe interval, leg) (paper, Shared
Space-Time Planner, Eq. 3).

gamma_i = STP((p_i(t0), t0), a_i, F_i^plan, Z_<i): the robot visits its waypoints
in order (pickup -> drop-off, or a stand-off), never enters a cell outside its
traversable set F_i^plan (true free cells minus ``walls``), and avoids every
vertex and swap reservation of Z. Visiting an intermediate waypoint costs no time.
The final waypoint counts only where the robot may then hold it forever.

The search is safe-interval path planning (SIPP): a state is a cell, one of its
safe intervals (the free times between two reservations) and the leg, so a wait
of any length is one transition, not one state per time step (queues at a shared
pickup no longer explode). Each state keeps its Pareto set of (arrival, moves)
labels: a later arrival with fewer moves is kept, so the result stays exactly
lexicographically optimal -- earliest arrival, then fewest moves -- as the
brute-force property test checks.

Search order is lexicographic on (arrival time, moves): the key (t + h, m + h)
with h the exact BFS distance through the remaining waypoints is monotone along
every path, so the first goal popped arrives earliest and, among the earliest,
with the fewest moves. Remaining ties prefer deeper labels, then the older
label, so the result is deterministic. A move is taken at its earliest safe
departure; the robot waits on its cell before it.

Once t passes the table's last change (``horizon_end``) only permanently held
cells still matter; the rest of the path is then the static BFS path, which
bounds every search (a failing one included) to t <= horizon_end.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections import deque
from collections.abc import Iterable, Sequence
from heapq import heappop, heappush
from typing import Any

from vah import native
from vah.planning.reservations import ReservationTable
from vah.planning.trajectory import Trajectory
from vah.world.grid import INF, Grid

STATS = {"searches": 0, "expanded": 0}

# The compiled search loop (``_sipp.c``): the same labels, keys, heap order and
# pruning as the loop below, so the same trajectory (tested); None runs the loop below.
_native: Any = native.load("vah.planning._sipp")
_M = 1 << 21
_MM = _M * _M  # key = ((t + h_time) * _M + m + h_moves) * _M + (_M - 1 - t)


# A search that has expanded this many labels asks two necessary conditions, each at
# most once: at the end of a large run most failing searches were walled in by robots
# that park on the way and spent 10^4 expansions (0.3-0.5 s each) proving it.
SEAL_AFTER = 200  # `_goal_sealed`: a few cells around the goal
RELAX_AFTER = 2000  # `_holds_allow`: one BFS over the robot's reach
SEAL_CELLS = 16  # the goal's pocket `_goal_sealed` explores before it gives up (93 of 97
# failing searches in three steps at the end of a 1000-robot run had pockets of 1-14 cells)


def _goal_sealed(
    grid: Grid,
    start: int,
    t0: int,
    goal: int,
    forever_from: list[int],
    walls: frozenset[int],
    dist: int,
) -> bool:
    """True proves that no trajectory reaches ``goal``: the pocket of cells around it
    that nobody holds (at most ``SEAL_CELLS``, without the start) is closed by walls and
    by held cells the robot cannot reach before their holds begin. ``dist`` is its
    distance to the goal with the cells held at t0 as walls (the search's heuristic),
    so it reaches a held cell x no earlier than t0 + dist - d(x, goal), d through the
    pocket (the triangle inequality)."""
    if start == goal:
        return False
    nb = grid.neighbours
    depth = {goal: 0}
    shut: set[int] = set()
    q = deque([goal])
    while q:
        c = q.popleft()
        dc = depth[c] + 1
        for x in nb[c]:
            if x == start:
                return False  # (a start on a wall of its own is still left)
            if x in depth or x in shut or x in walls:
                continue
            h = forever_from[x]
            if h < INF:
                if t0 + max(1, dist - dc) < h:
                    return False  # it may pass x before its hold: no proof
                shut.add(x)
                continue
            if len(depth) >= SEAL_CELLS:
                return False
            depth[x] = dc
            q.append(x)
    return True


def _holds_allow(
    grid: Grid,
    start: int,
    t0: int,
    waypoints: list[int],
    forever_from: list[int],
    walls: frozenset[int],
) -> bool:
    """A necessary condition for `plan_path` to succeed: the waypoints can be reached in
    order when only the holds count (cell c is a wall from ``forever_from[c]`` on).
    Earliest arrivals by BFS, leg after leg from each waypoint's earliest arrival: with
    holds as the only reservations arriving earlier is never worse (a cell only closes),
    so every trajectory arrives at each cell no earlier than this BFS labels it. False
    means no trajectory exists; True proves nothing."""
    if _native is not None:  # the same BFS in C (reached or not: the order is free)
        return _native.holds_allow(
            grid.neighbours, grid.size, start, t0, list(waypoints), forever_from, walls
        )
    nb = grid.neighbours
    cur, t = start, t0
    for g in waypoints:
        if cur == g:
            continue
        seen = {cur: t}
        q = deque([cur])
        reached = False
        while q and not reached:
            c = q.popleft()
            a = seen[c] + 1
            for x in nb[c]:
                if x in seen or x in walls or a >= forever_from[x]:
                    continue
                seen[x] = a
                if x == g:
                    reached = True
                    break
                q.append(x)
        if not reached:
            return False
        cur, t = g, seen[g]
    return True


_UNIONS: dict[tuple[frozenset[int], frozenset[int]], frozenset[int]] = {}


def _union(walls: frozenset[int], parked: frozenset[int]) -> frozenset[int]:
    """walls | parked, the same object while both are: the distance cache is keyed by
    it, and a fleet's replans ask with the same few pairs for every robot."""
    key = (walls, parked)
    u = _UNIONS.get(key)
    if u is None:
        if len(_UNIONS) >= 256:
            _UNIONS.clear()
        u = _UNIONS[key] = walls | parked
    return u


def _static_path(
    grid: Grid, c: int, goal: int, d: Sequence[int], walls: frozenset[int]
) -> list[int] | None:
    """Walk down the distance map d from c to goal avoiding ``walls``: a shortest path
    (the cells after c) when d is exact for these walls or the walk never meets one
    of the extra walls; None when every downhill step is walled."""
    if _native is not None:  # the same walk in C (a Python read of an int32 map boxes an int)
        return _native.descend(grid.neighbours, grid.size, c, goal, d, walls)
    out = []
    nb = grid.neighbours
    while c != goal:
        dc = d[c] - 1
        for n in nb[c]:
            if d[n] == dc and n not in walls:
                c = n
                break
        else:
            return None
        out.append(c)
    return out


def _seg_search(
    grid: Grid, a: int, goal: int, d: Sequence[int], walls: frozenset[int]
) -> tuple[list[int] | None, Iterable[int] | None]:
    """A shortest path a -> goal in F minus ``walls`` by A* guided by d (exact on fewer
    walls, hence admissible; cells with d >= INF are never entered), the heap ordered by
    (g + d, -g, cell): (the cells after a, None), or (None, every cell given a g) when
    goal cannot be reached."""
    if _native is not None and grid.size < 1 << 20:  # the same search in C
        return _native.seg_search(grid.neighbours, grid.size, a, goal, d, walls)
    nbs = grid.neighbours
    gs = {a: 0}
    par = {a: -1}
    q = [(d[a], 0, a)]
    while q:
        _, ng, x = heappop(q)
        if x == goal:
            out = []
            while x != a:
                out.append(x)
                x = par[x]
            out.reverse()
            return out, None
        gx = -ng
        if gx > gs[x]:
            continue
        gn = gx + 1
        for y in nbs[x]:
            if y in walls or d[y] >= INF or gs.get(y, INF) <= gn:
                continue
            gs[y] = gn
            par[y] = x
            heappush(q, (gn + d[y], -gn, y))
    return None, gs


# the last pair `_same_sets` compared and its answer, one tuple (rebound whole: a
# thread reading it sees one pair's answer)
_SAME: tuple[Any, Any, bool] = (None, None, False)


def _same_sets(a: frozenset[int], b: frozenset[int]) -> bool:
    """a == b, remembered for the last pair of objects: robot after robot asks with the
    same two sets of thousands of cells (the static rest's walls and the heuristic's)."""
    global _SAME
    m = _SAME
    if m[0] is a and m[1] is b:
        return m[2]
    same = a == b
    _SAME = (a, b, same)
    return same


_INTS: list[int] = list(range(4096))  # shared int objects for times (E's rows)


def _ints(a: int, b: int) -> list[int]:
    """``list(range(a, b))`` for 0 <= a, from one shared list: a search's time bounds
    are rows of a few hundred times, which would otherwise be new int objects each."""
    global _INTS
    if b > len(_INTS):
        _INTS = list(range(max(b, 2 * len(_INTS))))
    return _INTS[a:b]


def plan_path(
    grid: Grid,
    start: int,
    t0: int,
    waypoints: list[int] | tuple[int, ...],
    table: ReservationTable,
    walls: frozenset[int] = frozenset(),
    horizon: int | None = None,
    weight: float = 1.0,
) -> Trajectory | None:
    """Plan one robot; returns None when no trajectory exists within the horizon.

    ``weight`` w > 1 orders the search by t + w h (weighted A*): the arrival is then at
    most w times the earliest (bounded suboptimal), for far fewer expansions on
    long queues; w = 1 is the exact search."""
    STATS["searches"] += 1
    # key primary = t * wd + h * wn (w = wn / wd); 1, 1 is today's exact order
    if weight == 1.0:
        wn = wd = 1
    else:
        wn, wd = round(weight * 64), 64
    wp = list(waypoints)
    L = len(wp)
    if L == 0:
        return Trajectory(t0, (start,))
    n = grid.size
    ff = table.forever_from
    goal = wp[-1]
    if ff[goal] < INF or grid.blocked[goal] or goal in walls:
        return None
    # walls for the heuristic: F_plan minus cells already held forever at t0
    parked = table.parked_at(t0)
    hwalls = _union(walls, parked) if parked else walls
    dh = [grid.distances(g, hwalls) for g in wp]

    def tails(d: Sequence[Sequence[int]]) -> list[int]:
        out = [0] * (L + 1)
        for k in range(L - 2, -1, -1):
            a = d[k + 1][wp[k]]
            out[k] = out[k + 1] + a if a < INF and out[k + 1] < INF else INF
        return out

    tail_h = tails(dh)
    # Past the table's end the rest of the path is a shortest path in F minus
    # walls minus every held cell. Those walls change with every reservation, so no
    # BFS map is built for them: a point-to-point A* guided by dh (exact on fewer
    # walls, hence admissible) gives each needed segment, cached for this call.
    # swalls = walls | every held cell, built on the first static segment (most
    # searches end before the table does and never need it)
    swalls: frozenset[int] | None = None
    same_walls = False
    segs: dict[tuple[int, int], list[int] | None] = {}
    # per waypoint, cells a failed A* reached: none of them reaches it either (with the
    # goal walled in by parked robots every label would otherwise search the region)
    dead: list[set[int]] = [set() for _ in range(L)]

    def seg(a: int, k: int) -> list[int] | None:
        """Shortest path a -> wp[k] in F minus swalls (the cells after a), or None."""
        nonlocal swalls, same_walls
        key = (a, k)
        if key in segs:
            return segs[key]
        if swalls is None:
            swalls = table.held_with(walls)
            same_walls = _same_sets(swalls, hwalls)
        hk = dh[k]
        g_ = wp[k]
        if hk[a] >= INF or g_ in swalls:
            segs[key] = None
            return None
        # downhill on dh first: exact whenever it is not walled in by held cells
        out = _static_path(grid, a, g_, hk, swalls)
        if out is None and not same_walls and a not in dead[k]:
            out, reached = _seg_search(grid, a, g_, hk, swalls)
            if out is None:
                assert reached is not None  # (every cell the failed search gave a g)
                dead[k].update(reached)
        segs[key] = out
        return out

    def static_rest(c: int, leg: int) -> list[int] | None:
        """The static path from c through wp[leg:], or None."""
        out = seg(c, leg)
        if out is None:
            return None
        out = list(out)
        for k in range(leg, L - 1):
            nxt = seg(wp[k], k + 1)
            if nxt is None:
                return None
            out.extend(nxt)
        return out

    t_last = table.horizon_end
    # Time bounds from the table itself, still consistent: an intermediate waypoint
    # can only be visited when its cell is free (E), the goal only after its last
    # reservation (gb). Queues at a shared pickup then cost no search.
    # E[k][i]: the earliest time >= t0 + i at which wp[k] is free (INF once it is held
    # for good, or t0 + span past the window): built from the cell's reserved times only
    span = max(0, t_last + 2 - t0)
    times = table.times  # cell -> its reserved times, or None
    nat_times = table._nat is not None
    E: list[list[int]] = []
    for k in range(L - 1):
        c = wp[k]
        fc = ff[c]
        hi = fc - t0 if fc - t0 < span else span  # times t0 + i < fc, for i < hi
        if hi < 0:
            hi = 0
        nxt0 = t0 + span if hi == span else INF  # past the window: free (or held)
        if nat_times:  # the same row in C (a queue's cell has hundreds of reserved times)
            E.append(times.free_row(c, t0, hi, span, nxt0))
            continue
        arr = _ints(t0, t0 + hi)
        if hi < span:
            arr.extend([INF] * (span - hi))
        rts = table.times_between(c, t0, t0 + hi)
        for x in reversed(rts):
            i = x - t0  # reserved: the next time's answer (latest first)
            arr[i] = arr[i + 1] if i + 1 < hi else nxt0
        E.append(arr)
    gb = table.last_vertex[goal] + 1
    legd = [dh[k + 1][wp[k]] for k in range(L - 1)]

    def htime(c: int, t: int, leg: int) -> int:
        tau = t + dh[leg][c]
        for k in range(leg, L - 1):
            i = tau - t0
            if i < span:
                tau = E[k][i]
            if tau >= INF:
                return INF
            tau += legd[k]
        return (tau if tau > gb else gb) - t

    if horizon is None:
        horizon = max(t0, t_last) + L * n + 1
    L1 = L + 1
    eres = table.edge
    lastv = table.last_vertex
    nbr = grid.neighbours

    leg = 0
    while leg < L - 1 and start == wp[leg]:
        leg += 1
    if leg == L - 1 and start == goal and table.can_end(goal, t0):
        return Trajectory(t0, (start,))
    h0 = dh[leg][start] + tail_h[leg]
    if h0 >= INF or t0 + h0 > horizon:
        return None
    ht0 = htime(start, t0, leg)
    if ht0 >= INF:
        return None

    if _native is not None:
        sid0 = (table.times_upto(start, t0) * L1 + leg) * n + start
        kind, cells, exp, fc, fl = _native.search(
            nbr, n, walls, times, ff, lastv, eres, dh, tail_h, wp, E, legd,
            gb, span, t0, t_last, horizon, wd, wn, start, leg, ht0, h0, sid0, goal,
            lambda: _goal_sealed(grid, start, t0, goal, ff, walls, dh[-1][start]),
            lambda: _holds_allow(grid, start, t0, wp, ff, walls),
            static_rest, SEAL_AFTER, RELAX_AFTER,
        )  # fmt: skip
        STATS["expanded"] += exp
        if kind == 0:
            return None
        if kind == 2:
            rest = static_rest(fc, fl)
            assert rest is not None  # it was found
            cells.extend(rest)
        return Trajectory(t0, tuple(cells))

    # Safe-interval search: a label is (cell, arrival time t, moves m, leg) in one
    # safe interval of its cell (between two reserved times); waiting inside the
    # interval is implicit. Labels of one (cell, interval, leg) state are kept
    # Pareto-optimal in (t, m): a later arrival with fewer moves is not dominated,
    # so the search stays exact for (arrival, moves), not only for arrival.
    lab = [(start, t0, 0, leg, -1)]  # (cell, arrival, moves, leg, parent label)
    alive = [True]
    iid0 = table.times_upto(start, t0)
    labels: dict[int, list[int]] = {(iid0 * L1 + leg) * n + start: [0]}
    heap: list[tuple[int, int]] = [(((t0 * wd + ht0 * wn) * _M + h0) * _M + (_M - 1 - t0), 0)]
    expanded = 0
    check_at = SEAL_AFTER  # then RELAX_AFTER, then never
    found: int | None = None
    static_from = -1
    nlab = 1  # len(lab)
    lab_append, alive_append = lab.append, alive.append
    nn = n * n
    L1n = L1 * n
    wdM, wnM, _M1 = wd * _M, wn * _M, _M - 1
    while heap:
        _, lid = heappop(heap)
        if lid < 0:  # a static completion: the path to a label, then the static path
            if not lid & 1:  # even: its key was exact
                static_from = (-2 - lid) >> 1
                break
            sl = (-1 - lid) >> 1  # odd: its key was a lower bound; make it exact
            c, t, m, leg, _ = lab[sl]
            rest = static_rest(c, leg)
            if rest is None:
                continue
            rem = len(rest)
            if rem == dh[leg][c] + tail_h[leg]:  # the bound was exact: still the least key
                static_from = sl
                break
            if t + rem <= horizon:
                heappush(heap, ((((t + rem) * wd * _M + m + rem) * _M + (_M - 1 - t)), -2 - 2 * sl))
            continue
        if not alive[lid]:
            continue
        alive[lid] = False  # expanded once
        c, t, m, leg, _ = lab[lid]
        if leg == L:
            found = lid
            break
        expanded += 1
        if expanded == check_at:  # one compare per expansion for both checks
            if check_at == SEAL_AFTER:
                check_at = RELAX_AFTER
                if _goal_sealed(grid, start, t0, goal, ff, walls, dh[-1][start]):
                    break  # the goal's pocket is closed: no trajectory (the same None, sooner)
            else:
                check_at = -1
                if not _holds_allow(grid, start, t0, wp, ff, walls):
                    break  # walled in by holds: no trajectory (the same None, sooner)
        if t >= t_last:
            rem = dh[leg][c] + tail_h[leg]  # a lower bound on the static rest
            if rem < INF and t + rem <= horizon:
                heappush(
                    heap, ((((t * wd + rem * wn) * _M + m + rem) * _M + (_M - 1 - t)), -1 - 2 * lid)
                )
            continue
        if t >= horizon:
            continue
        # last time the robot may stay on c: before its next reservation
        ts = times[c] or ()
        k = bisect_right(ts, t)
        e = ts[k] - 1 if k < len(ts) else INF
        if ff[c] <= e:
            e = ff[c] - 1
        amax = e + 1 if e < horizon else horizon  # latest arrival at a neighbour
        nm = m + 1
        dl = dh[leg]
        tl = tail_h[leg]
        wleg = wp[leg]
        last_leg = leg == L - 1
        two_left = leg == L - 2
        if two_left:
            E_leg = E[leg]
            legd_leg = legd[leg]
        legn = leg * n
        for nx in nbr[c]:
            if nx in walls:
                continue
            if nx != wleg:
                h = dl[nx] + tl
                if h >= INF:
                    continue
            tn = times[nx]
            ffn = ff[nx]
            a = t + 1
            if tn is None:  # nx never reserved: one interval, no swap possible
                if a > amax or a >= ffn:
                    continue
                arrivals: tuple | list = ((a, 0),)
            else:
                # the earliest arrival in every safe interval of nx that the window
                # [t + 1, amax] of departures from c reaches
                arrivals = []
                j = bisect_left(tn, a)
                ln = len(tn)
                sk = nx * n + c - nn  # the swap nx -> c between a - 1 and a: a * nn + sk
                while a <= amax and a < ffn:
                    if j < ln and tn[j] == a:  # nx reserved at a: skip the reserved run
                        a += 1
                        j += 1
                        continue
                    iend = tn[j] - 1 if j < ln else INF  # nx free on [a, iend]
                    if ffn <= iend:
                        iend = ffn - 1
                    lim = iend if iend < amax else amax
                    while a <= lim and a * nn + sk in eres:  # a swap
                        a += 1
                    if a <= lim:
                        arrivals.append((a, j))
                    if j >= ln:
                        break
                    a = tn[j]
            for a, j in arrivals:
                if nx == wleg:
                    nleg = leg
                    while nleg < L - 1 and nx == wp[nleg]:
                        nleg += 1
                    if nleg == L - 1 and nx == goal and ff[goal] >= INF and lastv[goal] <= a:
                        nleg = L
                    if nleg == L:
                        h = ht = 0
                    else:
                        h = dh[nleg][nx] + tail_h[nleg]
                        ht = htime(nx, a, nleg)
                    if h >= INF:
                        continue
                    sid = (j * L1 + nleg) * n + nx
                else:
                    nleg = leg
                    if last_leg:
                        ht = h if a + h >= gb else gb - a
                    elif two_left:  # htime inlined for the common pickup -> drop-off leg
                        tau = a + dl[nx]
                        if tau - t0 < span:
                            tau = E_leg[tau - t0]
                            if tau >= INF:
                                continue
                        tau += legd_leg
                        ht = (tau if tau > gb else gb) - a
                    else:
                        ht = htime(nx, a, leg)
                    sid = j * L1n + legn + nx
                if ht >= INF:
                    continue
                same = labels.get(sid)
                if same is None:
                    labels[sid] = [nlab]
                else:
                    dominated = False
                    for o in same:
                        lo = lab[o]
                        if lo[1] <= a and lo[2] <= nm:
                            dominated = True
                            break
                    if dominated:
                        continue
                    keep = []
                    for o in same:  # drop the labels the new one dominates
                        lo = lab[o]
                        if a <= lo[1] and nm <= lo[2]:
                            alive[o] = False
                        else:
                            keep.append(o)
                    keep.append(nlab)
                    labels[sid] = keep
                # the key (((a * wd + ht * wn) * _M + nm + h) * _M + (_M - 1 - a), expanded
                heappush(heap, ((a * wdM + ht * wnM + nm + h) * _M + _M1 - a, nlab))
                lab_append((nx, a, nm, nleg, lid))
                alive_append(True)
                nlab += 1
    STATS["expanded"] += expanded
    if found is None and static_from < 0:
        return None
    tail: list[int] = []
    if found is None:
        found = static_from
        rest = static_rest(lab[found][0], lab[found][3])
        assert rest is not None  # it was found
        tail = rest
    rev: list[int] = []  # the cells after the start, last first
    lid = found
    while lid > 0:
        cn, ta, _, _, par = lab[lid]
        rev.append(cn)
        pc, pt = lab[par][0], lab[par][1]
        if ta - 1 > pt:  # wait on the parent's cell, then move
            rev.extend([pc] * (ta - 1 - pt))
        lid = par
    rev.append(start)
    rev.reverse()
    cells = rev
    cells.extend(tail)
    return Trajectory(t0, tuple(cells))
