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
        """The trace step of ``fleet`` now: its robots' state and the step's scratch (events,
        and the plans of the robots whose plan changed, or of every robot)."""
        xy = self.xy
        rs = fleet.robots
        roles = [r.role for r in rs]
        standoffs = [r.standoff for r in rs]
        step = {
            "t": fleet.t,
            "positions": [xy[r.pos] for r in rs],
            "carrying": [r.carrying for r in rs],
            "delivered": [r.delivered for r in rs],
            "unresolved": [xy[c] for c in sorted(fleet.Xt)],
            "roles": roles if any(r is not None for r in roles) else None,
            "standoffs": [xy[s] if s is not None else None for s in standoffs]
            if any(s is not None for s in standoffs)
            else None,
            "events": list(fleet.step.events),
        }
        if self.plans:
            robots = range(fleet.n) if all_plans else sorted(fleet.step.changed)
            if robots:
                step["plans"] = {
                    str(i): [xy[c] for c in rs[i].plan.suffix(fleet.t).cells] for i in robots
                }
        self.steps.append(step)
        return step
