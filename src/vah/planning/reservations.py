"""The shared reservation table Z = (Z^V, Z^E) (paper, Shared Space-Time Planner, Eq. 2).

Incremental: ``reserve`` adds one trajectory and ``release`` removes it again, each
in O(len(trajectory)) (plus a bisect per cell), so a fleet can replan one robot --
release its old trajectory, plan, reserve the new one -- without rebuilding the
table from every other robot (O(N * T)). After any sequence of reserve/release the
table equals one built from scratch from the trajectories still reserved (tested).

Layout of the data, all read by the planner's hot loop:

- ``times[cell]``: the sorted distinct times at which cell is reserved (None for a
  cell not reserved now; a list, not a dict, so the per-cell loops index it): the
  vertex test; the safe intervals of safe-interval path planning lie between them;
- ``shared``: ``t * n + cell`` -> how many reserved trajectories occupy cell at t,
  for the states two or more occupy (an absent state reserved in ``times`` has
  one), so that a consistent set of trajectories costs no dict entry per state;
  ``vertex`` gives every state's count;
- ``edge``: ``(t * n + a) * n + b`` -> count, for a move a -> b between t and t + 1;
- with the compiled loops (``_sipp``) ``times`` is a ``Times`` (each cell's times as
  an int32 array; ``times[cell]`` reads as the list above) and ``shared`` and ``edge``
  are ``Counts`` (int64 hash maps that read as dicts): the loops then make no int
  object per key or time. A table keeps the kind it was made with (``_nat``);
- ``forever_from[cell]``: the earliest end time of a held trajectory ending on
  cell (``INF`` if none): a finished or parked robot holds its last cell from then
  on; ``held`` is the same as a dict over held cells only;
- ``last_vertex[cell]``: the latest reserved time of cell (-1 if none);
- ``horizon_end``: the latest end time of any reserved trajectory: after it only
  held cells matter; never below ``floor`` while anything is reserved.

A table may hold whole trajectories, their past included, for a fleet that keeps
one table across steps (`vah.methods.Fleet`): with ``set_floor(t)`` every answer
for times >= t is then the one a table of the trajectories' suffixes from t gives.

Trajectories are reserved by value: ``release(traj, hold)`` must be given the same
trajectory (and ``hold``) that was reserved. Counts make overlapping trajectories
(an inconsistent set) safe to add and remove.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from typing import Any

from vah import native
from vah.planning.trajectory import Trajectory
from vah.world.grid import INF

PARKED_TIMES = 64  # `ReservationTable.parked_at` keeps its answers for this many times
HELD_WALLS = 64  # `ReservationTable.held_with` keeps its answers for this many walls objects

# The per-cell loops of reserve and release in C (``_sipp.c``), on its Counts and Times:
# the same contents as the loops below give in dicts and lists (tested); None runs those.
_native: Any = native.load("vah.planning._sipp")


def _counts() -> Any:
    """An empty count map: the compiled ``Counts`` (no int object per key; the planner's
    hot loops read it in place), or a dict without the compiled loops."""
    return _native.Counts() if _native is not None else {}


class ReservationTable:
    __slots__ = (
        "n",
        "_nat",
        "shared",
        "edge",
        "times",
        "forever_from",
        "last_vertex",
        "held",
        "_held_ends",
        "_ends",
        "horizon_end",
        "floor",
        "_parked",
        "_parked_last",
        "_hold_h",
        "_hold_c",
        "_parked_k",
        "_multi_v",
        "_multi_e",
        "_held_with",
    )

    def __init__(self, ncells: int) -> None:
        self.n = ncells
        # count maps: the compiled Counts (a dict of ints in C) where it is built
        self.shared: dict[int, int] = _counts()
        self.edge: dict[int, int] = _counts()
        # the compiled loops, or None: chosen once, for the table's life (its maps' types)
        self._nat = _native
        # cell -> its reserved times: the compiled Times, or a list of lists / None
        self.times: Any = _native.Times(ncells) if _native is not None else [None] * ncells
        self.forever_from: list[int] = [INF] * ncells
        self.last_vertex: list[int] = [-1] * ncells
        self.held: dict[int, int] = {}  # cell -> time from which it is held forever
        self._held_ends: dict[int, list[int]] = {}  # cell -> end times of held trajectories
        self._ends: dict[int, int] = {}  # end time -> number of trajectories ending then
        self.horizon_end = 0  # latest time at which the table still changes
        self.floor = 0  # horizon_end is at least this while anything is reserved
        self._parked: dict[int, frozenset[int]] = {}  # `parked_at`'s answers by t
        self._parked_last: frozenset[int] | None = None  # its last answer
        # ``held`` sorted by time: the times, and the cells in the same order; the
        # cells held by t are then a prefix, and `parked_at`'s answers are also kept
        # by its length until a hold changes
        self._hold_h: list[int] = []
        self._hold_c: list[int] = []
        self._parked_k: dict[int, frozenset[int]] = {}
        # how many counts of vertex / edge are above 1 (len(shared); none: the compiled
        # release looks at no count and deletes each move with one dict operation)
        self._multi_v = 0
        self._multi_e = 0
        self._held_with: dict[int, tuple[frozenset[int], frozenset[int]]] = {}  # `held_with`

    def copy(self) -> ReservationTable:
        t = ReservationTable.__new__(ReservationTable)
        t.n = self.n
        t.shared = self.shared.copy()
        t.edge = self.edge.copy()
        t._nat = self._nat
        if self._nat is not None:
            t.times = self.times.copy()
        else:
            t.times = [ts[:] if ts is not None else None for ts in self.times]
        t.forever_from = list(self.forever_from)
        t.last_vertex = list(self.last_vertex)
        t.held = dict(self.held)
        t._held_ends = {c: v[:] for c, v in self._held_ends.items()}
        t._ends = dict(self._ends)
        t.horizon_end = self.horizon_end
        t.floor = self.floor
        t._parked = dict(self._parked)
        t._parked_last = self._parked_last
        t._hold_h, t._hold_c = self._hold_h[:], self._hold_c[:]
        t._parked_k = dict(self._parked_k)
        t._multi_v, t._multi_e = self._multi_v, self._multi_e
        t._held_with = {}
        return t

    def set_floor(self, t: int) -> None:
        """From now on the table is asked about times >= t only: a reserved trajectory
        ending before t holds its last cell, which is what its suffix from t says, and
        ``horizon_end`` is what a table of suffixes (each ending at t or later) has."""
        self.floor = t
        if self._ends and self.horizon_end < t:
            self.horizon_end = t

    def reserve(self, traj: Trajectory, hold: bool = True) -> None:
        """Reserve every state and transition of ``traj``; with ``hold`` its last cell
        stays reserved for all later times (a finished or parked robot)."""
        n, t0, cells = self.n, traj.t0, traj.cells
        shared, edge, lastv, times = self.shared, self.edge, self.last_vertex, self.times
        prev = -1
        t = t0 - 1
        nat = self._nat
        if nat is not None:  # (the compiled maps take only the compiled loops)
            if type(cells) is not tuple:
                cells = tuple(cells)
            dv, de = nat.reserve_cells(shared, edge, times, lastv, n, t0, cells)
            self._multi_v += dv
            self._multi_e += de
        else:
            for c in cells:
                t += 1
                ts = times[c]
                present = False
                if ts is None:
                    times[c] = [t]
                elif ts[-1] < t:
                    ts.append(t)
                else:
                    i = bisect_left(ts, t)
                    present = i < len(ts) and ts[i] == t
                    if not present:
                        ts.insert(i, t)
                if present:
                    key = t * n + c
                    cnt = shared.get(key, 1) + 1
                    shared[key] = cnt
                    if cnt == 2:
                        self._multi_v += 1
                elif t > lastv[c]:
                    lastv[c] = t
                if prev != c and prev >= 0:
                    ek = ((t - 1) * n + prev) * n + c
                    if ek in edge:
                        if edge[ek] == 1:
                            self._multi_e += 1
                        edge[ek] += 1
                    else:
                        edge[ek] = 1
                prev = c
        end = t0 + len(cells) - 1
        if hold:
            last = cells[-1]
            self._held_ends.setdefault(last, []).append(end)
            old = self.forever_from[last]
            if end < old:
                self.forever_from[last] = end
                self.held[last] = end
                self._move_hold(last, old, end)
        self._ends[end] = self._ends.get(end, 0) + 1
        if end > self.horizon_end:
            self.horizon_end = end
        if self.horizon_end < self.floor:
            self.horizon_end = self.floor

    def release(self, traj: Trajectory, hold: bool = True) -> None:
        """Remove a trajectory reserved earlier with ``reserve(traj, hold)``: the table
        is then what it would be had ``traj`` never been reserved. O(len(traj))."""
        n, t0, cells = self.n, traj.t0, traj.cells
        shared, edge, lastv, times = self.shared, self.edge, self.last_vertex, self.times
        prev = -1
        nat = self._nat
        if nat is not None:
            if type(cells) is not tuple:
                cells = tuple(cells)
            dv, de = nat.release_cells(
                shared, edge, times, lastv, n, t0, cells, self._multi_v, self._multi_e
            )
            self._multi_v -= dv
            self._multi_e -= de
        else:
            for k, c in enumerate(cells):
                t = t0 + k
                key = t * n + c
                cnt = shared.get(key) if shared else None
                if cnt is not None:  # another trajectory still occupies (c, t)
                    if cnt > 2:
                        shared[key] = cnt - 1
                    else:
                        del shared[key]
                        self._multi_v -= 1
                else:
                    ts = times[c]
                    i = bisect_left(ts, t) if ts else 0
                    if not ts or i == len(ts) or ts[i] != t:
                        raise KeyError(f"release: cell {c} at t={t} is not reserved")
                    del ts[i]
                    if ts:
                        lastv[c] = ts[-1]
                    else:
                        lastv[c] = -1
                        times[c] = None
                if prev >= 0 and prev != c:
                    ek = ((t - 1) * n + prev) * n + c
                    cnt = edge[ek]
                    if cnt > 1:
                        edge[ek] = cnt - 1
                        if cnt == 2:
                            self._multi_e -= 1
                    else:
                        del edge[ek]
                prev = c
        end = t0 + len(cells) - 1
        if hold:
            last = cells[-1]
            ends = self._held_ends[last]
            ends.remove(end)
            old = self.held[last]
            if ends:
                self.forever_from[last] = self.held[last] = new = min(ends)
            else:
                del self._held_ends[last]
                del self.held[last]
                self.forever_from[last] = new = INF
            if new != old:
                self._move_hold(last, old, new)
        cnt = self._ends[end]
        if cnt > 1:
            self._ends[end] = cnt - 1
        else:
            del self._ends[end]
            if not self._ends:
                self.horizon_end = 0
            elif end >= self.horizon_end:
                self.horizon_end = max(max(self._ends), self.floor)

    def parked_at(self, t: int) -> frozenset[int]:
        """The cells held forever from t or earlier (robots parked by then). Kept for each
        t until a hold at or before it changes (a fleet's replans ask it once per robot
        with the same t, and `keep_prefix`'s probes at t + k for a few k), and by how
        many holds it has until any hold changes (probes at other t's with the same
        holds); the same object while its cells are, so the caches downstream
        (heuristic walls, distance maps) hit by identity."""
        pm = self._parked
        s = pm.get(t)
        if s is not None:
            return s
        k = bisect_right(self._hold_h, t)
        s = self._parked_k.get(k)
        if s is None:
            s = frozenset(self._hold_c[:k])
            last = self._parked_last
            if last is not None and s == last:
                s = last
            self._parked_k[k] = s
        if len(pm) >= PARKED_TIMES:
            pm.clear()
        pm[t] = self._parked_last = s
        return s

    def held_with(self, walls: frozenset[int]) -> frozenset[int]:
        """``walls`` | every cell held forever (at any time): the planner's walls past the
        table's end. Kept for each walls object until a hold changes (a fleet's replans
        ask it with the same walls, robot after robot)."""
        m = self._held_with
        got = m.get(id(walls))
        if got is not None and got[0] is walls:
            return got[1]
        held = self.held
        out = walls.union(held) if held else walls
        if len(m) >= HELD_WALLS:
            m.clear()
        m[id(walls)] = (walls, out)  # (the entry keeps walls alive: its id stays its own)
        return out

    def _move_hold(self, c: int, old: int, new: int) -> None:
        """Cell c's hold moved from time ``old`` to ``new`` (INF: none): the sorted index
        follows, and the answers of `parked_at` for t >= min(old, new) are stale."""
        hh, hc = self._hold_h, self._hold_c
        if old < INF:
            i = bisect_left(hh, old)
            while hc[i] != c:  # (other cells held from the same time)
                i += 1
            del hh[i], hc[i]
        if new < INF:
            i = bisect_right(hh, new)
            hh.insert(i, new)
            hc.insert(i, c)
        self._parked_k.clear()
        self._held_with.clear()
        h = min(old, new)
        pm = self._parked
        if pm:
            for t in [t for t in pm if t >= h]:
                del pm[t]

    @property
    def vertex(self) -> dict[int, int]:
        """``t * n + cell`` -> how many reserved trajectories occupy cell at t, for every
        reserved state (built from ``times`` and ``shared``: for tests and checks)."""
        n, shared = self.n, self.shared
        return {
            t * n + c: shared.get(t * n + c, 1) for c, ts in enumerate(self.times) if ts for t in ts
        }

    def times_between(self, c: int, lo: int, hi: int) -> list[int]:
        """Cell c's reserved times t with lo <= t < hi, ascending."""
        if self._nat is not None:
            return self.times.between(c, lo, hi)
        ts = self.times[c]
        return ts[bisect_left(ts, lo) : bisect_left(ts, hi)] if ts else []

    def times_upto(self, c: int, t: int) -> int:
        """How many of cell c's reserved times are <= t (the safe interval t is in)."""
        if self._nat is not None:
            return self.times.bisect_right(c, t)
        return bisect_right(self.times[c] or (), t)

    def vertex_free(self, c: int, t: int) -> bool:
        if self.forever_from[c] <= t:
            return False
        ts = self.times[c]
        if not ts or ts[-1] < t:
            return True
        i = bisect_left(ts, t)
        return ts[i] != t

    def move_free(self, a: int, b: int, t: int) -> bool:
        """May a robot move a -> b between t and t + 1 (vertex at t + 1, no swap)?"""
        n = self.n
        return self.vertex_free(b, t + 1) and ((t * n + b) * n + a) not in self.edge

    def free_along(self, traj: Trajectory) -> bool:
        """Is every state and move of ``traj`` free, and may it end where it ends?"""
        cells, t0 = traj.cells, traj.t0
        if _native is not None and type(cells) is tuple:  # the same loop in C
            return _native.free_along(
                cells, t0, self.forever_from, self.times, self.edge, self.last_vertex, self.n
            )
        if not self.vertex_free(cells[0], t0):
            return False
        for k in range(1, len(cells)):
            if not self.move_free(cells[k - 1], cells[k], t0 + k - 1):
                return False
        return self.can_end(cells[-1], t0 + len(cells) - 1)

    def can_end(self, c: int, t: int) -> bool:
        """May a trajectory end on c at t and hold it forever (nobody uses c later)?"""
        return self.forever_from[c] >= INF and self.last_vertex[c] <= t

    def state(self) -> tuple:
        """Everything that defines the table, for equality checks (tests)."""
        return (
            self.vertex,
            dict(self.edge.items()),
            {c: ts for c, ts in enumerate(self.times) if ts is not None},
            self.forever_from,
            self.last_vertex,
            self.held,
            self.horizon_end,
        )
