"""Space-time trajectories gamma_i (paper, Shared Space-Time Planner)."""

from __future__ import annotations

from dataclasses import dataclass
from operator import ne
from typing import Any

from vah import native

_native: Any = native.load("vah.planning._sipp")


@dataclass(frozen=True, slots=True)
class Trajectory:
    """gamma_i = ((p(t0), t0), ..., (p(t_f), t_f)) as cell ids from ``t0``.

    A finished trajectory holds its last cell for every later time (goal holding).
    """

    t0: int
    cells: tuple[int, ...]

    @property
    def end(self) -> int:
        return self.t0 + len(self.cells) - 1

    @property
    def last(self) -> int:
        return self.cells[-1]

    def at(self, t: int) -> int:
        k = t - self.t0
        if k <= 0:
            return self.cells[0]
        if k >= len(self.cells):
            return self.cells[-1]
        return self.cells[k]

    def suffix(self, t: int) -> Trajectory:
        """The rest of the trajectory from time ``t`` (holding the last cell)."""
        k = t - self.t0
        if k <= 0:
            return self
        if k >= len(self.cells):
            return Trajectory(t, (self.cells[-1],))
        return Trajectory(t, self.cells[k:])

    def moves(self) -> int:
        if _native is not None:  # the same count in C (the planner asks it of every replan)
            return int(_native.count_moves(self.cells))
        c = self.cells
        return sum(map(ne, c, c[1:]))  # steps that change cell (True counts 1)

    @staticmethod
    def wait(t0: int, cell: int) -> Trajectory:
        return Trajectory(t0, (cell,))
