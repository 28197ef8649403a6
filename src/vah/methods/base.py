"""The fleet state that methods read and plan on, and the method Protocol.

`Fleet` is the shared world of one run from t_H on: positions, jobs, the claim X
and the unresolved set X_t (paper, Eq. unresolved_claim_update), every robot's
trajectory, role and traversable set F_i^plan (paper, Execution with the Shared
Planner; SPEC.md / Planner). Methods change it only through ``assign`` and
``replan``; the engine (`vah.sim`) executes it step by step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from vah.planning import (
    PlanFailure,
    Request,
    ReservationTable,
    Trajectory,
    keep_prefix,
    plan_fleet,
    plan_path,
)
from vah.sensing import Visibility
from vah.world import INF, Grid, Job

# Beliefs: which cells a robot's planner treats as blocked beyond G_true
TRUTH = "truth"  # F: Nominal and Hold
CLAIM = "claim"  # F \ X: Naive Replan
UNRESOLVED = "unresolved"  # F \ X_t: Verify, Adapt, Stop, Rest
SNAPSHOT = "snapshot"  # F \ X_{t_H}, frozen: Rule-based VAH's Adapt

# What a trajectory is for
JOB = "job"
STANDOFF = "standoff"
IDLE = "idle"
WAIT = "wait"  # waits in place until its method releases it


@dataclass
class Fleet:
    grid: Grid
    vis: Visibility
    jobs: tuple[Job, ...]
    t: int
    pos: list[int]
    carrying: list[bool]
    delivered: list[bool]
    plans: list[Trajectory]
    X: frozenset[int] = frozenset()
    Xt: set[int] = field(default_factory=set)
    seen_at: dict[int, int] = field(default_factory=dict)
    t_H: int | None = None
    trusted: list[Trajectory] = field(default_factory=list)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    guard_claims: bool = True
    purpose: list[str] = field(default_factory=list)
    targets: list[tuple[int, ...]] = field(default_factory=list)
    belief: list[str] = field(default_factory=list)
    snapshot: frozenset[int] = frozenset()
    roles: list[str | None] = field(default_factory=list)
    standoff: list[int | None] = field(default_factory=list)
    watch: list[frozenset[int] | None] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)  # this step's events, for the trace
    changed: set[int] = field(default_factory=set)  # robots whose plan changed this step
    stale: set[int] = field(default_factory=set)  # robots whose replan failed; retried each step
    planned_for: list[tuple[int, ...]] = field(default_factory=list)  # targets each current plan reaches
    counters: dict[str, int] = field(default_factory=dict)
    keep_safe: bool = True  # a safe trajectory is replaced only by one with fewer moves, arriving no later
    prefer_prefix: bool = True  # among equally good replans, the one following the old trajectory longest
    extra: dict = field(default_factory=dict)  # method-specific record for the trace
    _xt_frozen: frozenset[int] | None = None

    def __post_init__(self) -> None:
        n = len(self.jobs)
        if not self.purpose:
            self.purpose = [IDLE if self.delivered[i] else JOB for i in range(n)]
        if not self.targets:
            self.targets = [self.job_waypoints(i) for i in range(n)]
        self.belief = self.belief or [TRUTH] * n
        self.roles = self.roles or [None] * n
        self.standoff = self.standoff or [None] * n
        self.watch = self.watch or [None] * n
        self.planned_for = self.planned_for or list(self.targets)
        for k in ("guard_waits", "replans", "plan_calls", "plan_failures"):
            self.counters.setdefault(k, 0)

    @property
    def n(self) -> int:
        return len(self.jobs)

    # -- beliefs -----------------------------------------------------------------
    def unresolved(self) -> frozenset[int]:
        if self._xt_frozen is None:
            self._xt_frozen = frozenset(self.Xt)
        return self._xt_frozen

    def resolve(self, cells: set[int]) -> None:
        """Commit scan evidence: observed claimed cells leave X_t (paper, Eq. 5)."""
        if cells:
            self.Xt -= cells
            for c in cells:
                self.seen_at.setdefault(c, self.t)
            self._xt_frozen = None

    def walls(self, i: int) -> frozenset[int]:
        """F \\ F_i^plan for robot i."""
        b = self.belief[i]
        if b == TRUTH:
            return frozenset()
        if b == CLAIM:
            return self.X
        if b == UNRESOLVED:
            return self.unresolved()
        return self.snapshot & self.X

    def guard_blocked(self, i: int, c: int) -> bool:
        """May robot i not enter c now? (SPEC.md / Execution and the safety guard)"""
        return (self.guard_claims and c in self.Xt) or c in self.walls(i)

    # -- jobs ----------------------------------------------------------------------
    def job_waypoints(self, i: int) -> tuple[int, ...]:
        if self.delivered[i]:
            return ()
        j = self.jobs[i]
        return (j.dropoff,) if self.carrying[i] else (j.pickup, j.dropoff)

    def active(self) -> list[int]:
        """Robots whose job is not yet delivered (J_t)."""
        return [i for i in range(self.n) if not self.delivered[i]]

    def set_target(self, i: int, purpose: str, targets: tuple[int, ...] = ()) -> None:
        """Give robot i a purpose; a stand-off is visited on the way to its job when
        the job is reachable from there (the scan on arrival resolves the watch, and the
        robot is replanned then), else the trajectory ends on the stand-off."""
        self.purpose[i] = purpose
        if purpose == JOB:
            targets = self.job_waypoints(i)
        elif purpose == STANDOFF and targets and not self.delivered[i]:
            job = self.job_waypoints(i)
            if self.reachable(i, targets + job):
                targets = targets + job
        self.targets[i] = targets
        if purpose in (IDLE, WAIT) or not targets:
            self.plans[i] = Trajectory.wait(self.t, self.pos[i])
            self.planned_for[i] = ()
            self.changed.add(i)

    # -- planning ------------------------------------------------------------------
    def replan(self, robots: list[int]) -> None:
        """Plan ``robots`` in this priority order from (p_i(t), t) against every other
        robot's current trajectory, reserved first (paper, Execution with the Shared
        Planner). Robots with nothing to reach wait in place. Raises `PlanFailure`."""
        t = self.t
        todo = []
        for i in robots:
            if self.purpose[i] in (IDLE, WAIT) or not self.targets[i]:
                self.plans[i] = Trajectory.wait(t, self.pos[i])
                self.planned_for[i] = ()
                self.changed.add(i)
            else:
                todo.append(i)
        if not todo:
            return
        mine = set(todo)
        fixed = {j: self.plans[j].suffix(t) for j in range(self.n) if j not in mine}
        reqs = [Request(i, self.pos[i], t, self.targets[i], self.walls(i),
                        self.plans[i].suffix(t).cells if self.prefer_prefix else ()) for i in todo]
        self.counters["plan_calls"] += 1
        try:
            out = plan_fleet(self.grid, reqs, fixed, rng=self.rng)
        except PlanFailure:
            self.counters["plan_failures"] += 1
            raise
        self.counters["replans"] += len(out)
        for i, tr in out.items():
            self.plans[i] = tr
            self.planned_for[i] = self.targets[i]
            self.changed.add(i)

    def parked(self) -> list[int]:
        """Idle robots parked where they stand (obstacles for reachability, SPEC.md)."""
        return [i for i in range(self.n) if self.purpose[i] == IDLE]

    def reachable(self, i: int, targets: tuple[int, ...] | None = None, walls: frozenset[int] | None = None) -> bool:
        """Can robot i reach its targets in order, with its walls and parked robots blocked?"""
        targets = self.targets[i] if targets is None else targets
        walls = self.walls(i) if walls is None else walls
        pk = frozenset(self.pos[j] for j in self.parked() if j != i)
        w = walls | pk if pk else walls
        at = self.pos[i]
        for g in targets:
            if self.grid.distances(g, w)[at] >= INF:
                return False
            at = g
        return True

    def plan_or_wait(self, robots: list[int]) -> list[int]:
        """Replan ``robots``; those whose targets are unreachable in their F_i^plan wait
        in place (returned). A planning failure marks the robots stale (retried each step)."""
        blocked = [i for i in robots if self.purpose[i] not in (IDLE, WAIT) and self.targets[i] and not self.reachable(i)]
        for i in blocked:
            self.plans[i] = Trajectory.wait(self.t, self.pos[i])
            self.planned_for[i] = ()
            self.changed.add(i)
        go = [i for i in robots if i not in blocked]
        try:
            self.replan(go)
            self.stale.difference_update(go)
        except PlanFailure:
            # the old plans stay (they are mutually consistent; the guard covers the
            # rest) and these robots are replanned again next step
            self.stale.update(go)
        return blocked

    def improve(self, robots: list[int]) -> list[int]:
        """Replan ``robots`` one at a time, each against every other robot's current
        trajectory; robots not yet replanned keep theirs reserved. A robot's old
        trajectory therefore stays feasible for it (walls only shrink as X_t does), so
        no replan is worse than the plan it replaces and robots do not thrash as
        evidence arrives. A robot whose targets changed gets a new plan or, failing
        that, is marked stale (retried next step). Returns the robots whose targets
        are unreachable (they wait in place)."""
        t = self.t
        # robots with new targets first, together and in priority order (their old
        # plans serve nothing now and would only block each other)
        fresh = [i for i in robots if self.planned_for[i] != self.targets[i]
                 and self.purpose[i] not in (IDLE, WAIT) and self.targets[i]]
        blocked = self.plan_or_wait(fresh) if fresh else []
        for i in robots:
            if i in fresh and (i in blocked or i not in self.stale):
                continue  # planned above (a fresh robot that failed gets one more try alone)
            if self.purpose[i] in (IDLE, WAIT) or not self.targets[i]:
                if self.plans[i].suffix(t).cells != (self.pos[i],):
                    self.plans[i] = Trajectory.wait(t, self.pos[i])
                    self.changed.add(i)
                self.planned_for[i] = ()
                continue
            if not self.reachable(i):
                blocked.append(i)
                self.plans[i] = Trajectory.wait(t, self.pos[i])
                self.planned_for[i] = ()
                self.changed.add(i)
                continue
            table = ReservationTable(self.grid.size)
            for j in range(self.n):
                if j != i:
                    table.reserve(self.plans[j].suffix(t))
            self.counters["plan_calls"] += 1
            tr = plan_path(self.grid, self.pos[i], t, self.targets[i], table, self.walls(i))
            if tr is None and self.purpose[i] == STANDOFF and len(self.targets[i]) > 1:
                # the job behind the stand-off is blocked for now (a robot waits on a
                # station, say): go and look first; the robot is replanned on arrival
                u = self.standoff[i]
                self.targets[i] = (u,) if u in self.targets[i] else self.targets[i][:1]
                tr = plan_path(self.grid, self.pos[i], t, self.targets[i], table, self.walls(i))
            if tr is None:
                if self.planned_for[i] != self.targets[i]:
                    self.stale.add(i)
                    self.counters["plan_failures"] += 1
                continue
            self.counters["replans"] += 1
            self.stale.discard(i)
            cur = self.plans[i].suffix(t)
            if self.prefer_prefix:
                tr = keep_prefix(self.grid, cur.cells, t, self.targets[i], table, self.walls(i), tr)
            if (self.keep_safe and self.planned_for[i] == self.targets[i] and self.safe(i, cur)
                    and not (tr.moves() < cur.moves() and tr.end <= cur.end)):
                continue  # never make a safe robot worse: keep its trajectory
            if tr != cur:
                self.plans[i] = tr
                self.changed.add(i)
            self.planned_for[i] = self.targets[i]
        return blocked

    def safe(self, i: int, tr: Trajectory) -> bool:
        """Does ``tr`` stay inside robot i's traversable set F_i^plan?"""
        w = self.walls(i)
        return not w or w.isdisjoint(tr.cells)

    def log(self, kind: str, **data) -> None:
        self.events.append({"type": kind, "t": self.t, **data})


class Controller(Protocol):
    """A method's decisions over one run (paper, Baselines and Methodology)."""

    def begin(self, fleet: Fleet) -> None:
        """At t_H, after the initial scan: set roles, beliefs and plans."""

    def update(self, fleet: Fleet, seen: frozenset[int]) -> None:
        """After each step's scans; ``seen`` = S_t intersected with X_{t-1}."""

    def finished(self, fleet: Fleet) -> bool:
        """True when the method has nothing left to do once every job is delivered."""


