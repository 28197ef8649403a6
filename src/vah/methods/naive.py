"""Naive Replan (paper, Baselines): accept X as walls, F_i^plan = F \\ X, replan once at t_H."""

from __future__ import annotations

from vah.methods.base import CLAIM, Fleet
from vah.methods.registry import METHODS


class NaiveReplan:
    def begin(self, fleet: Fleet) -> None:
        for r in fleet.robots:
            r.belief = CLAIM
        fleet.replan_all(list(range(fleet.n)))

    def update(self, fleet: Fleet, seen: frozenset[int]) -> None:
        pass  # never updates its belief; scans count only for coverage

    def on_claim(self, fleet: Fleet, cells: frozenset[int], t: int) -> None:
        """A later claim (repeated claims): X grew, so every robot replans on
        the new F \\ X (through the planning service: a failed batch falls back to one
        robot at a time)."""
        everyone = list(range(fleet.n))
        fleet.plan(everyone, fresh=everyone)

    def finished(self, fleet: Fleet) -> bool:
        return True


METHODS.register("naive", "accepts the claim: every robot replans once on F \\ X", NaiveReplan)
