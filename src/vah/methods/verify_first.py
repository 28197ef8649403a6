"""Verification-first baselines and Rule-based VAH (paper, Baselines; SPEC.md / Methods).

- Verify-Min: the greedy cover's inspectors go to their stand-offs (F \\ X_t) and
  resume their jobs once their own assigned cells are observed; every other robot
  waits in place until verification completes.
- Verify-All: the Verify-Min inspectors, then every other robot goes to the nearest
  distinct stand-off with a non-empty visible set; each resumes once its own
  watch cells are observed.
- Rule-based VAH: the Verify-Min inspectors; every other robot Holds (B_i empty),
  Adapts around X_{t_H} (B_i non-empty, f_i = 1) or Stops (f_i = 0) by
  Eq. (baseline_rule_vah), decided once at t_H and never revised. Stop waits until
  its blocking cells B_i are observed, then plans on F \\ X_t.

A later claim (repeated claims) is treated as a new claim: inspections
restart from the current X_t, every robot with a job goes back to it, the current
trajectories become the trusted ones, and the method's decision at t_H is made again.
"""

from __future__ import annotations

from vah.methods.base import JOB, SNAPSHOT, STANDOFF, TRUTH, UNRESOLVED, WAIT, Fleet
from vah.methods.registry import METHODS
from vah.verification import greedy_cover, standoffs
from vah.verification.roles import Role


def cover(fleet: Fleet, robots: list[int]):
    U = fleet.unresolved()
    # real cells: walls
    so = standoffs(
        fleet.grid, fleet.vis, U, U | fleet.known_real, fleet.positions(), fleet.parked(), robots
    )
    return so, greedy_cover(so, U, robots)


def _record_inspectors(fleet: Fleet, picks) -> None:
    """The inspectors' stand-offs and assigned cells, for the trace."""
    cell = fleet.grid.cell
    fleet.extra["inspectors"] = [
        {"robot": i, "standoff": list(cell(u)), "cells": [list(cell(c)) for c in sorted(cells)]}
        for i, u, cells in picks
    ]


class _Inspecting:
    """Shared machinery: inspectors with watch sets, resuming when their cells are seen."""

    name = "verify-min"
    stuck_limit = 25  # steps an inspector may stay unplannable before waiting robots are released

    def __init__(self) -> None:
        self.watch: dict[int, frozenset[int]] = {}  # inspector -> assigned cells still relevant
        self.inspecting: set[int] = set()
        self.waiting: set[int] = set()
        self.stuck = 0

    def begin(self, fleet: Fleet) -> None:
        """At t_H: pick the inspectors and hold the others (each method its own way)."""
        raise NotImplementedError

    def _start(self, fleet: Fleet):
        """Greedy cover over the robots with jobs; its inspectors are dispatched and
        every robot plans on F \\ X_t until its method says otherwise."""
        job = fleet.active()
        so, picks = cover(fleet, job)
        for r in fleet.robots:
            r.belief = UNRESOLVED
        for i, u, cells in picks:
            self._dispatch(fleet, i, u, cells)
        return job, so, picks

    def _dispatch(self, fleet: Fleet, i: int, u: int, cells: frozenset[int]) -> None:
        r = fleet.robots[i]
        r.role, r.standoff, r.watch, r.belief = Role.VERIFY, u, cells, UNRESOLVED
        fleet.set_target(i, STANDOFF, (u,))
        self.watch[i] = cells
        self.inspecting.add(i)

    def _resume(self, fleet: Fleet, i: int, role: Role | None = Role.RESUME) -> None:
        r = fleet.robots[i]
        if role is not None:
            r.role = role
        r.standoff, r.watch, r.belief = None, None, UNRESOLVED
        fleet.set_target(i, JOB)

    def _movers(self, fleet: Fleet) -> list[int]:
        first = sorted(i for i in self.inspecting)
        rest = sorted(
            i
            for i, r in enumerate(fleet.robots)
            if r.purpose == JOB and r.belief == UNRESOLVED and i not in self.inspecting
        )
        return first + rest

    def _check_inspectors(self, fleet: Fleet) -> list[int]:
        done = [i for i in sorted(self.inspecting) if not (self.watch[i] & fleet.Xt)]
        for i in done:
            self.inspecting.discard(i)
            self._resume(fleet, i, self.resumed_role)
        return done

    resumed_role: Role | None = Role.RESUME

    def _unstick(self, fleet: Fleet) -> bool:
        if self.inspecting and any(i in fleet.stale for i in self.inspecting):
            self.stuck += 1
        else:
            self.stuck = 0
        if self.stuck > self.stuck_limit and self.waiting:
            fleet.counters["released_stuck"] = fleet.counters.get("released_stuck", 0) + 1
            fleet.log(
                "release",
                robots=sorted(self.waiting),
                reason="inspectors cannot reach their stand-offs",
            )
            self._release(fleet)
            return True
        return False

    def _release(self, fleet: Fleet) -> None:
        for i in sorted(self.waiting):
            self._resume(fleet, i)
        self.waiting.clear()

    def finished(self, fleet: Fleet) -> bool:
        return not self.inspecting

    def on_claim(self, fleet: Fleet, cells: frozenset[int], t: int) -> None:
        """A later claim: treated as a new claim (module docstring). The inspectors of
        the first claim stay in the trace's ``inspectors``; later ones go to
        ``later_inspectors``."""
        first = fleet.extra.get("inspectors")
        self._reset(fleet)
        self.begin(fleet)
        fleet.extra.setdefault("later_inspectors", []).append(
            {"t": t, "inspectors": fleet.extra.get("inspectors", [])}
        )
        if first is not None:
            fleet.extra["inspectors"] = first

    def _reset(self, fleet: Fleet) -> None:
        back = []
        for i in fleet.active():
            r = fleet.robots[i]
            r.role, r.standoff, r.watch = None, None, None
            if r.purpose != JOB:
                r.belief = UNRESOLVED
                fleet.set_target(i, JOB)
                back.append(i)
        self.inspecting.clear()
        self.watch.clear()
        self.waiting.clear()
        self.stuck = 0
        if back:
            fleet.plan(back, fresh=back)
        fleet.trusted = [r.plan.suffix(fleet.t) for r in fleet.robots]


class VerifyMin(_Inspecting):
    def begin(self, fleet: Fleet) -> None:
        job, _, picks = self._start(fleet)
        for i in job:
            if i not in self.inspecting:
                self.waiting.add(i)
                fleet.robots[i].role = Role.WAIT
                fleet.set_target(i, WAIT)
        _record_inspectors(fleet, picks)
        if not self.inspecting:
            self._release(fleet)
        movers = self._movers(fleet)
        fleet.plan(movers, fresh=movers)

    def update(self, fleet: Fleet, seen: frozenset[int]) -> None:
        done = self._check_inspectors(fleet)
        released = False
        if self.waiting and not self.inspecting:
            self._release(fleet)
            released = True
        released |= self._unstick(fleet)
        if seen or done or released:
            fleet.plan(self._movers(fleet))


class VerifyAll(VerifyMin):
    def begin(self, fleet: Fleet) -> None:
        job, so, picks = self._start(fleet)
        used = {u for _, u, _ in picks}
        extra = []
        for i in job:
            if i in self.inspecting:
                continue
            options = sorted(
                (d, u) for u, d in so.feasible(i).items() if u not in used and so.visible[u]
            )
            if not options:
                self._resume(fleet, i)
                continue
            _, u = options[0]
            used.add(u)
            self._dispatch(fleet, i, u, so.visible[u])
            extra.append((i, u, so.visible[u]))
        _record_inspectors(fleet, picks + extra)
        movers = self._movers(fleet)
        fleet.plan(movers, fresh=movers)


class RuleVAH(_Inspecting):
    resumed_role = None  # roles never change after t_H

    def __init__(self) -> None:
        super().__init__()
        self.stopped: dict[int, frozenset[int]] = {}

    def begin(self, fleet: Fleet) -> None:
        job, _, picks = self._start(fleet)
        fleet.snapshot = fleet.unresolved()
        parked = fleet.parked_cells()
        for i in job:
            if i in self.inspecting:
                continue
            r = fleet.robots[i]
            B = fleet.X & set(fleet.trusted[i].cells)
            if not B:
                r.role, r.belief = Role.HOLD, TRUTH
                continue
            if fleet.reachable(i, fleet.job_waypoints(i), fleet.X | parked):
                r.role, r.belief = Role.ADAPT, SNAPSHOT
            else:
                r.role, r.belief = Role.STOP, UNRESOLVED
                fleet.set_target(i, WAIT)
                self.stopped[i] = frozenset(B)
        _record_inspectors(fleet, picks)
        # Hold trajectories stay as trusted (reserved first); inspectors, then Adapt, are planned
        adapt = [i for i in job if fleet.robots[i].role == Role.ADAPT]
        todo = sorted(self.inspecting) + adapt
        fleet.plan(todo, fresh=todo)

    def update(self, fleet: Fleet, seen: frozenset[int]) -> None:
        done = self._check_inspectors(fleet)
        go = [i for i, B in sorted(self.stopped.items()) if not (B & fleet.Xt)]
        for i in go:
            del self.stopped[i]
            fleet.set_target(i, JOB)
        if seen or done or go:
            fleet.plan(self._movers(fleet))

    def _reset(self, fleet: Fleet) -> None:
        self.stopped.clear()
        super()._reset(fleet)

    def finished(self, fleet: Fleet) -> bool:
        return not self.inspecting


METHODS.register(
    "verify-min",
    "greedy-cover inspectors verify first; everyone else waits",
    VerifyMin,
    verifies=True,
)
METHODS.register(
    "verify-all",
    "every robot goes to a stand-off and verifies before resuming",
    VerifyAll,
    verifies=True,
)
METHODS.register(
    "rule-vah",
    "Verify-Min's inspectors; the others Hold / Adapt / Stop by a fixed rule",
    RuleVAH,
    verifies=True,
)
