"""Nominal: the no-claim reference (paper, Baselines). The trusted plan continues."""

from __future__ import annotations

from vah.methods.base import TRUTH, Fleet
from vah.methods.registry import METHODS


class Nominal:
    def begin(self, fleet: Fleet) -> None:
        fleet.guard_claims = False
        for r in fleet.robots:
            r.belief = TRUTH
        if fleet.t_H is None or not fleet.trusted:  # a mission from t = 0: plan it
            fleet.replan_all(list(range(fleet.n)))

    def update(self, fleet: Fleet, seen: frozenset[int]) -> None:
        pass

    def on_claim(self, fleet: Fleet, cells: frozenset[int], t: int) -> None:
        pass  # ignores every claim (real cells are walls for it through the engine)

    def finished(self, fleet: Fleet) -> bool:
        return True


METHODS.register("nominal", "no claim: every robot keeps its trusted plan (the reference)", Nominal)
