"""Records one step of a `Fleet` as a trace step (docs/trace-format.md)."""

from __future__ import annotations

from vah.methods.base import Fleet


class Recorder:
    def __init__(self, fleet: Fleet, plans: bool = True) -> None:
        g = fleet.grid
        self.xy = [[c % g.width, c // g.width] for c in range(g.size)]
        self.steps: list[dict] = []
        self.plans = plans

    def record(self, fleet: Fleet, all_plans: bool = False) -> dict:
        xy = self.xy
        step = {
            "t": fleet.t,
            "positions": [xy[p] for p in fleet.pos],
            "carrying": list(fleet.carrying),
            "delivered": list(fleet.delivered),
            "unresolved": [xy[c] for c in sorted(fleet.Xt)],
            "roles": list(fleet.roles) if any(r is not None for r in fleet.roles) else None,
            "standoffs": [xy[s] if s is not None else None for s in fleet.standoff]
            if any(s is not None for s in fleet.standoff)
            else None,
            "events": list(fleet.events),
        }
        if self.plans:
            robots = range(fleet.n) if all_plans else sorted(fleet.changed)
            if robots:
                step["plans"] = {
                    str(i): [xy[c] for c in fleet.plans[i].suffix(fleet.t).cells] for i in robots
                }
        self.steps.append(step)
        return step
