"""Among equally good trajectories, the one that stays longest on a reference.

A replanned robot (an Adapt detour, a verifier's way to its stand-off) usually has
many trajectories of the same arrival time and number of moves. Taking the one
that follows its previous trajectory for as long as possible defers the detour:
cells resolved on the way (the robot's own scans see two cells ahead) then shorten
it at the next replan instead of after the robot has already turned away. The
result is exactly as good as the planner's (same arrival, same moves), so this is
a tie-break, not a change of objective.

If the reference's first k steps followed by an optimal continuation are optimal,
so are its first k' < k steps (followed by the rest of that same trajectory): the
longest such k is found by bisection, one search per probe.
"""

from __future__ import annotations

from typing import Any

from vah import native
from vah.planning.astar import _union, plan_path
from vah.planning.reservations import ReservationTable
from vah.planning.trajectory import Trajectory
from vah.world.grid import INF, Grid

_EMPTY: dict[int, ReservationTable] = {}
_native: Any = native.load("vah.planning._sipp")  # the reference walk in C (`_sipp.prefix`)


def _empty(size: int) -> ReservationTable:
    """An empty table of ``size`` cells, shared: the probes of a ghost only read it
    (`plan_path` reserves nothing), and a new one is three lists of ``size`` items."""
    tb = _EMPTY.get(size)
    if tb is None or tb._ends:  # (never reserved into: checked anyway)
        tb = _EMPTY[size] = ReservationTable(size)
    return tb


def _walk(
    grid: Grid,
    reference: tuple[int, ...],
    limit: int,
    t0: int,
    wp: list[int],
    leg: int,
    walls: frozenset[int],
    table: ReservationTable,
) -> tuple[list[int], list[int]]:
    """The reference's prefix that is still admissible (walls, reservations) and ends
    before its last waypoint, as the waypoint index and the moves after each step k
    (from k = 0, at waypoint index ``leg``; k < ``limit``): `keep_prefix`'s walk
    (`_sipp.prefix` in C)."""
    legs = [leg]
    moves = [0]
    blocked = grid.blocked
    for k in range(1, limit):
        a, b = reference[k - 1], reference[k]
        t = t0 + k - 1
        if a == b:
            if not table.vertex_free(b, t + 1):
                break
        elif b in walls or blocked[b] or not table.move_free(a, b, t):
            break
        if leg == len(wp) - 1 and b == wp[-1]:
            break  # the continuation must still reach the goal
        while leg < len(wp) - 1 and b == wp[leg]:
            leg += 1
        legs.append(leg)
        moves.append(moves[-1] + (a != b))
    return legs, moves


def keep_prefix(
    grid: Grid,
    reference: tuple[int, ...],
    t0: int,
    waypoints: tuple[int, ...],
    table: ReservationTable,
    walls: frozenset[int],
    best: Trajectory,
    slack: int = 0,
    ghost: bool = False,
    weight: float = 1.0,
) -> Trajectory:
    """``best`` (an optimal trajectory from (reference[0], t0)), or an equally good
    one that shares the longest prefix with ``reference``. With ``slack`` > 0 the
    trajectory may have up to ``slack`` more moves and arrive up to ``slack`` steps
    later than ``best`` (a provisional detour that starts later: VAH's lazy Adapt).
    ``weight`` is the probes' search weight (`plan_path`): with w > 1 a probe may miss
    an equally good continuation, so the prefix kept is then only as long as found."""
    if not reference or reference[0] != best.cells[0] or len(best.cells) < 2:
        return best
    target_end, target_moves = best.end + slack, best.moves() + slack
    # the reference's prefix that is still admissible (walls, reservations) and ends
    # before its last waypoint; remaining waypoints and moves after each step
    wp = list(waypoints)
    leg = 0
    while leg < len(wp) - 1 and reference[0] == wp[leg]:
        leg += 1
    limit = min(len(reference), len(best.cells))
    if _native is not None and type(reference) is tuple and type(walls) in (frozenset, set):
        # the same walk in C (a reference is hundreds of steps, walked per replan)
        legs, moves = _native.prefix(
            reference, limit, t0, wp, leg, walls, grid.blocked, table.forever_from,
            table.times, table.edge, table.n,
        )  # fmt: skip
    else:
        legs, moves = _walk(grid, reference, limit, t0, wp, leg, walls, table)
    kmax = len(legs) - 1
    if kmax == 0 or tuple(best.cells[: kmax + 1]) == tuple(reference[: kmax + 1]):
        return best

    # exact distances through the remaining waypoints with the static walls and, unless
    # the probes plan on the empty table (ghost), the cells held for good at t0 (a probe
    # starts at t0 + k > t0, when they are still held): a lower bound on any
    # continuation, so most failing probes need no search. The same maps as best's
    # search had (its heuristic): no BFS.
    parked = frozenset() if ghost else table.parked_at(t0)
    lw = _union(walls, parked) if parked else walls
    dist = [grid.distances(g, lw) for g in wp]

    def lower(k: int) -> int:
        c, total = reference[k], 0
        for j in range(legs[k], len(wp)):
            d = dist[j][c]
            if d >= INF:
                return d
            total, c = total + d, wp[j]
        return total

    static = _empty(grid.size) if ghost else table

    def attempt(k: int) -> Trajectory | None:
        lb = lower(k)
        if moves[k] + lb > target_moves or t0 + k + lb > target_end:
            return None
        rest = plan_path(
            grid,
            reference[k],
            t0 + k,
            tuple(wp[legs[k] :]),
            static if ghost else table,
            walls,
            weight=weight,
        )
        if rest is None or rest.end > target_end or moves[k] + rest.moves() > target_moves:
            return None
        return Trajectory(t0, tuple(reference[:k]) + rest.cells)

    # best itself may already share a prefix: start the bisection there
    lo = 0
    while lo < kmax and best.cells[lo + 1] == reference[lo + 1]:
        lo += 1
    found = best
    hi = kmax
    while lo < hi:
        mid = (lo + hi + 1) // 2
        tr = attempt(mid)
        if tr is not None:
            lo, found = mid, tr
        else:
            hi = mid - 1
    return found
