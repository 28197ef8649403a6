"""Records one step of a `Fleet` as a trace step (docs/trace-format.md)."""

from __future__ import annotations

from typing import Any

from vah import native
from vah.methods.base import Fleet

_native: Any = native.load("vah.sim._step")


class Recorder:
    def __init__(self, fleet: Fleet, plans: bool = True) -> None:
        g = fleet.grid
        self.xy = [[c % g.width, c // g.width] for c in range(g.size)]
        self.steps: list[dict] = []
        self.plans = plans
        self._xt: tuple[frozenset[int], list[list[int]]] | None = None

    def record(self, fleet: Fleet, all_plans: bool = False) -> dict:
        """The trace step of ``fleet`` now: its robots' state and the step's scratch (events,
        and the plans of the robots whose plan changed, or of every robot)."""
        xy = self.xy
        rs = fleet.robots
        if _native is not None:  # the same lists from C (`vah.sim._step`)
            positions, carrying, delivered, roles, sos = _native.columns(rs, xy)
        else:
            positions = [xy[r.pos] for r in rs]
            carrying = [r.carrying for r in rs]
            delivered = [r.delivered for r in rs]
            roles = [r.role for r in rs]
            roles = roles if any(r is not None for r in roles) else None
            sos = [xy[r.standoff] if r.standoff is not None else None for r in rs]
            sos = sos if any(s is not None for s in sos) else None
        xt = self._xt  # X_t sorted once per X_t (it changes at scans only)
        if xt is None or xt[0] != fleet.Xt:
            xt = self._xt = (frozenset(fleet.Xt), [xy[c] for c in sorted(fleet.Xt)])
        step = {
            "t": fleet.t,
            "positions": positions,
            "carrying": carrying,
            "delivered": delivered,
            "unresolved": list(xt[1]),
            "roles": roles,
            "standoffs": sos,
            "events": list(fleet.step.events),
        }
        if self.plans:
            robots = range(fleet.n) if all_plans else sorted(fleet.step.changed)
            if robots and _native is not None:  # the same lists from C
                step["plans"] = _native.plans(rs, list(robots), fleet.t, xy)
            elif robots:
                step["plans"] = {
                    str(i): [xy[c] for c in rs[i].plan.suffix(fleet.t).cells] for i in robots
                }
        self.steps.append(step)
        return step
