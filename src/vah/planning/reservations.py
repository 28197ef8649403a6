"""The shared reservation table Z = (Z^V, Z^E) (paper, Shared Space-Time Planner, Eq. 2).

Vertex reservations are ints ``t * n + cell``, edge reservations ints
``(t * n + a) * n + b`` for a move a -> b between t and t + 1, so that every check
on the search's hot path is one set lookup. A reserved trajectory holds its last
cell from its end time on (``forever_from``).
"""

from __future__ import annotations

from vah.planning.trajectory import Trajectory
from vah.world.grid import INF


class ReservationTable:
    __slots__ = ("n", "vertex", "edge", "forever_from", "last_vertex", "horizon_end", "held")

    def __init__(self, ncells: int) -> None:
        self.n = ncells
        self.vertex: set[int] = set()
        self.edge: set[int] = set()
        self.forever_from: list[int] = [INF] * ncells
        self.last_vertex: list[int] = [-1] * ncells
        self.horizon_end = 0  # latest time at which the table still changes
        self.held: dict[int, int] = {}  # cell -> time from which it is held forever

    def copy(self) -> ReservationTable:
        t = ReservationTable.__new__(ReservationTable)
        t.n = self.n
        t.vertex = set(self.vertex)
        t.edge = set(self.edge)
        t.forever_from = list(self.forever_from)
        t.last_vertex = list(self.last_vertex)
        t.horizon_end = self.horizon_end
        t.held = dict(self.held)
        return t

    def reserve(self, traj: Trajectory, hold: bool = True) -> None:
        """Reserve every state and transition of ``traj``; with ``hold`` its last cell
        stays reserved for all later times (a finished or parked robot)."""
        n, t0, cells = self.n, traj.t0, traj.cells
        vertex, edge, lastv = self.vertex, self.edge, self.last_vertex
        prev = -1
        for k, c in enumerate(cells):
            t = t0 + k
            vertex.add(t * n + c)
            if t > lastv[c]:
                lastv[c] = t
            if prev >= 0 and prev != c:
                edge.add(((t - 1) * n + prev) * n + c)
            prev = c
        end = t0 + len(cells) - 1
        if hold:
            last = cells[-1]
            if end < self.forever_from[last]:
                self.forever_from[last] = end
                self.held[last] = end
        if end > self.horizon_end:
            self.horizon_end = end

    def vertex_free(self, c: int, t: int) -> bool:
        return self.forever_from[c] > t and (t * self.n + c) not in self.vertex

    def move_free(self, a: int, b: int, t: int) -> bool:
        """May a robot move a -> b between t and t + 1 (vertex at t + 1, no swap)?"""
        n = self.n
        return self.vertex_free(b, t + 1) and ((t * n + b) * n + a) not in self.edge

    def can_end(self, c: int, t: int) -> bool:
        """May a trajectory end on c at t and hold it forever (nobody uses c later)?"""
        return self.forever_from[c] >= INF and self.last_vertex[c] <= t
