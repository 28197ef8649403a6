"""Space-time A* over (cell, time, leg) (paper, Shared Space-Time Planner, Eq. 3).

gamma_i = STP((p_i(t0), t0), a_i, F_i^plan, Z_<i): the robot visits its waypoints
in order (pickup -> drop-off, or a stand-off), never enters a cell outside its
traversable set F_i^plan (true free cells minus ``walls``), and avoids every
vertex and swap reservation of Z. Visiting an intermediate waypoint costs no time.
The final waypoint counts only where the robot may then hold it forever.

Search order is lexicographic on (arrival time, moves): the key (t + h, m + h)
with h the exact BFS distance through the remaining waypoints is monotone along
every path, so the first goal popped arrives earliest and, among the earliest,
with the fewest moves. Remaining ties prefer deeper states, then the smaller
state id, so the result is deterministic.

Once t passes the table's last change (``horizon_end``) only permanently held
cells still matter; the rest of the path is then the static BFS path, which
bounds every search (a failing one included) to t <= horizon_end.
"""

from __future__ import annotations

from heapq import heappop, heappush

from vah.planning.reservations import ReservationTable
from vah.planning.trajectory import Trajectory
from vah.world.grid import INF, Grid

STATS = {"searches": 0, "expanded": 0}
_M = 1 << 21
_MM = _M * _M  # key = ((t + h_time) * _M + m + h_moves) * _M + (_M - 1 - t)


def _static_path(grid: Grid, c: int, legs: list[int], dists: list[list[int]], walls: frozenset[int]) -> list[int]:
    out = []
    nb = grid.neighbours
    for k, goal in enumerate(legs):
        d = dists[k]
        while c != goal:
            dc = d[c] - 1
            for n in nb[c]:
                if d[n] == dc and n not in walls:
                    c = n
                    break
            else:  # pragma: no cover - distances are exact, a step always exists
                raise AssertionError("static path lost")
            out.append(c)
    return out


def plan_path(
    grid: Grid,
    start: int,
    t0: int,
    waypoints: list[int] | tuple[int, ...],
    table: ReservationTable,
    walls: frozenset[int] = frozenset(),
    horizon: int | None = None,
) -> Trajectory | None:
    """Plan one robot; returns None when no trajectory exists within the horizon."""
    STATS["searches"] += 1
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
    held_at = table.held
    parked = frozenset(c for c, t in held_at.items() if t <= t0)
    held = frozenset(held_at)
    hwalls = walls | parked if parked else walls
    swalls = walls | held if held else walls
    dh = [grid.distances(g, hwalls) for g in wp]

    def tails(d: list[list[int]]) -> list[int]:
        out = [0] * (L + 1)
        for k in range(L - 2, -1, -1):
            a = d[k + 1][wp[k]]
            out[k] = out[k + 1] + a if a < INF and out[k + 1] < INF else INF
        return out

    tail_h = tails(dh)
    # the static maps (cells held forever as walls) are built only if the search
    # outlives the table: most searches end before it, and these walls change often
    static: list = []

    def static_maps() -> tuple[list[list[int]], list[int]]:
        if not static:
            ds_ = [grid.distances(g, swalls) for g in wp] if swalls != hwalls else dh
            static.extend((ds_, tails(ds_)))
        return static[0], static[1]
    t_last = table.horizon_end
    # Time bounds from the table itself, still consistent: an intermediate waypoint
    # can only be visited when its cell is free (E), the goal only after its last
    # reservation (gb). Queues at a shared pickup then cost no search.
    span = max(0, t_last + 2 - t0)
    vres_ = table.vertex
    E: list[list[int]] = []
    for k in range(L - 1):
        c = wp[k]
        arr = [0] * span
        nxt = t0 + span
        if ff[c] < nxt:
            nxt = INF
        for i in range(span - 1, -1, -1):
            tau = t0 + i
            if ff[c] <= tau:
                arr[i] = INF
            elif tau * n + c in vres_:
                arr[i] = nxt
            else:
                arr[i] = nxt = tau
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
    vres, eres = table.vertex, table.edge
    lastv = table.last_vertex
    nbw = grid.with_wait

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

    s0 = (t0 * L1 + leg) * n + start
    best = {s0: 0}
    parent: dict[int, int] = {s0: -1}
    heap: list[tuple[int, int]] = [(((t0 + ht0) * _M + h0) * _M + (_M - 1 - t0), s0)]
    closed: set[int] = set()
    expanded = 0
    found: int | None = None
    while heap:
        _, s = heappop(heap)
        if s < 0:  # a static completion: the path to state -1-s, then the BFS path
            found = s
            break
        if s in closed:
            continue
        closed.add(s)
        c = s % n
        rest = s // n
        leg = rest % L1
        t = rest // L1
        if leg == L:
            found = s
            break
        m = best[s]
        expanded += 1
        if t >= t_last:
            ds, tail_s = static_maps()
            rem = ds[leg][c] + tail_s[leg]
            if rem < INF and t + rem <= horizon:
                heappush(heap, ((((t + rem) * _M + m + rem) * _M + (_M - 1 - t)), -1 - s))
            continue
        if t >= horizon:
            continue
        nt = t + 1
        vbase = nt * n
        ec = t * n * n + c
        dl = dh[leg]
        tl = tail_h[leg]
        wleg = wp[leg]
        sbase = (nt * L1 + leg) * n
        cw = (nt * _M + m) * _M + (_M - 1 - nt)  # key of a wait, less the h terms
        cm = cw + _M  # key of a move, less the h terms
        last_leg = leg == L - 1
        for nx in nbw[c]:
            if ff[nx] <= nt or (vbase + nx) in vres:
                continue
            if nx == c:
                nm, base = m, cw
            else:
                if nx in walls or (ec + nx * n) in eres:
                    continue
                nm, base = m + 1, cm
            if nx == wleg:
                nleg = leg
                while nleg < L - 1 and nx == wp[nleg]:
                    nleg += 1
                if nleg == L - 1 and nx == goal and ff[goal] >= INF and lastv[goal] <= nt:
                    nleg = L
                if nleg == L:
                    h = ht = 0
                else:
                    h = dh[nleg][nx] + tail_h[nleg]
                    ht = htime(nx, nt, nleg)
                ns = (nt * L1 + nleg) * n + nx
            else:
                h = dl[nx] + tl
                ht = (h if nt + h >= gb else gb - nt) if last_leg else htime(nx, nt, leg)
                ns = sbase + nx
            if h >= INF or ht >= INF:
                continue
            if best.get(ns, INF) <= nm:
                continue
            best[ns] = nm
            parent[ns] = s
            heappush(heap, (ht * _MM + h * _M + base, ns))
    STATS["expanded"] += expanded
    if found is None:
        return None
    tail: list[int] = []
    if found < 0:
        s = -1 - found
        c = s % n
        leg = (s // n) % L1
        ds, _ = static_maps()
        tail = _static_path(grid, c, wp[leg:], ds[leg:], swalls)
        found = s
    cells = []
    s = found
    while s >= 0:
        cells.append(s % n)
        s = parent[s]
    cells.reverse()
    cells.extend(tail)
    return Trajectory(t0, tuple(cells))
