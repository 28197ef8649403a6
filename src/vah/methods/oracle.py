"""Oracle: the reference of partly true claims (docs/semantics.md, "Oracle").

It knows at t_H which claimed cells are real and plans on the true map: the real
cells are walls (F_i^plan = F minus them), the false ones are ignored (no guard on
X_t, like Nominal). Robots whose trusted trajectory enters a real cell are replanned
at t_H, the others keep theirs. With no real cell (p = 0) it is Nominal exactly.
"""

from __future__ import annotations

from vah.methods.base import ORACLE, Fleet
from vah.methods.registry import METHODS


class Oracle:
    def begin(self, fleet: Fleet) -> None:
        fleet.guard_claims = False
        for r in fleet.robots:
            r.belief = ORACLE
        if fleet.t_H is None or not fleet.trusted:  # a mission from t = 0: plan it
            fleet.replan_all(list(range(fleet.n)))
            return
        self.on_claim(fleet, fleet.X, fleet.t)

    def on_claim(self, fleet: Fleet, cells: frozenset[int], t: int) -> None:
        """It knows the truth of a claim when it arrives (at t_H, or a later claim of
        repeated claims): robots whose trajectory enters a real cell are replanned."""
        real = fleet.real
        hit = [
            i
            for i in range(fleet.n)
            if real and not real.isdisjoint(fleet.robots[i].plan.suffix(t).cells[1:])
        ]
        if hit:
            fleet.plan(hit, fresh=hit)

    def update(self, fleet: Fleet, seen: frozenset[int]) -> None:
        pass

    def finished(self, fleet: Fleet) -> bool:
        return True


METHODS.register(
    "oracle",
    "knows at t_H which claimed cells are real; plans on the true map (the reference "
    "when claims are partly true)",
    Oracle,
)
