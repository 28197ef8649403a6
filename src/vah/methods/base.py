"""The fleet state that methods read and plan on, and the method Protocol.

`Fleet` holds one run from t_H on: the world-wide state (grid, sensing, jobs, t, the
claim X and the unresolved set X_t (paper, Eq. unresolved_claim_update), the real
cells) beside one `RobotState` per robot (position, job progress, trajectory, purpose
and targets, belief F_i^plan, role, stand-off and watch set; paper, Execution with the
Shared Planner; SPEC.md / Planner). Trajectories change only through its planning
service (`Fleet.plan`; `replan` / `replan_all` for a whole batch; the contract is
`Fleet.plan`'s docstring and docs/semantics.md, "Planning"). The engine (`vah.sim`)
executes the fleet step by step and owns the per-step scratch (`StepScratch`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from itertools import accumulate
from operator import ne
from typing import Protocol

import numpy as np

from vah.planning import (
    PlanFailure,
    Request,
    ReservationTable,
    Trajectory,
    draw_failed_orders,
    keep_prefix,
    plan_fleet,
    plan_path,
)
from vah.sensing import Visibility
from vah.verification.roles import Role
from vah.world import INF, Grid, Job, morph


class Belief(StrEnum):
    """Which cells a robot's planner treats as blocked beyond G_true (SPEC.md)."""

    TRUTH = "truth"  # F: Nominal and Hold
    CLAIM = "claim"  # F \ X: Naive Replan
    UNRESOLVED = "unresolved"  # F \ X_t: Verify, Adapt, Stop, Rest
    SNAPSHOT = "snapshot"  # F \ X_{t_H}, frozen: Rule-based VAH's Adapt
    ORACLE = "oracle"  # F minus the real claimed cells, known at t_H: the Oracle reference


class Purpose(StrEnum):
    """What a robot's trajectory is for."""

    JOB = "job"
    STANDOFF = "standoff"
    IDLE = "idle"
    WAIT = "wait"  # waits in place until its method releases it


# short names used throughout the methods
TRUTH, CLAIM, UNRESOLVED, SNAPSHOT, ORACLE = (
    Belief.TRUTH,
    Belief.CLAIM,
    Belief.UNRESOLVED,
    Belief.SNAPSHOT,
    Belief.ORACLE,
)
JOB, STANDOFF, IDLE, WAIT = Purpose.JOB, Purpose.STANDOFF, Purpose.IDLE, Purpose.WAIT

# Orders a batch of `Fleet.plan` tries with the bounded planner (large fleets) before
# its robots are planned one at a time: with 1000 robots on warehouse-20-40-10-2-1, 168
# of 293 batches failed in all seven orders (7.1 of their 15.2 CPU s went to orders 3-7)
# and 2 succeeded in the third or fourth (docs/semantics.md).
BATCH_ORDERS = 2


def wall_free_legs(grid: Grid, p: int, targets: tuple[int, ...]) -> list[int]:
    """The static length of each leg p -> targets[0] -> ... on F without walls (cached
    maps, no search): a lower bound on any route through the targets in order."""
    legs = [p, *targets]
    return [grid.static_map(b)[a] for a, b in zip(legs, legs[1:], strict=False)]


def _fresh_is_cheaper(fixed_cells: int, batch_cells: int) -> bool:
    """`Fleet.replan`: plan in a new table of the fixed trajectories (``fixed_cells``
    states) rather than release the batch's (``batch_cells``) from the fleet's table
    and, on failure, reserve them back. The answer is the same either way (tested)."""
    return fixed_cells < batch_cells


def _shared(a: tuple[int, ...], b: tuple[int, ...]) -> int:
    """Length of the common prefix of two cell sequences."""
    k, m = 0, min(len(a), len(b))
    while k < m and a[k] == b[k]:
        k += 1
    return k


def _first_wall(ref: tuple[int, ...], walls: frozenset[int], blocked: Sequence[int]) -> int:
    """The index of the first cell of ``ref`` after its start that is a wall or blocked
    (``len(ref)`` if none): a trajectory from the same start that avoids the walls
    shares no longer prefix with ``ref``."""
    for k in range(1, len(ref)):
        c = ref[k]
        if c in walls or blocked[c]:
            return k
    return len(ref)


def _waypoints(job: Job, carrying: bool, delivered: bool) -> tuple[int, ...]:
    """The cells a robot must still reach for its job: pickup then drop-off, the drop-off
    alone once carrying, nothing once delivered."""
    if delivered:
        return ()
    return (job.dropoff,) if carrying else (job.pickup, job.dropoff)


@dataclass(slots=True)
class RobotState:
    """One robot's state in a `Fleet` (paper, Problem Formulation and Methodology).

    Written by the engine (``pos``, ``carrying``, ``delivered``; a pickup drops the pickup
    from ``targets`` and ``planned_for``), by the planning service (``plan``,
    ``planned_for``; ``targets`` when a stand-off's job leg is dropped) and by the
    robot's method (``purpose``, ``targets``, ``belief``, ``role``, ``standoff``,
    ``watch``)."""

    pos: int  # p_i(t), a cell id of the grid
    carrying: bool  # picked up, not yet delivered
    delivered: bool  # the job is done (the robot is in J \ J_t)
    plan: Trajectory  # the trajectory it follows from t on
    purpose: Purpose = Purpose.JOB  # what the trajectory is for
    targets: tuple[int, ...] = ()  # the cells the trajectory must reach, in order
    belief: Belief = Belief.TRUTH  # which cells its planner treats as blocked (`Fleet.walls`)
    role: Role | None = None  # its method's role (Verify, Adapt, Hold, ...), None before any
    standoff: int | None = None  # a verifier's stand-off u_i
    watch: frozenset[int] | None = None  # a verifier's watch set W_i
    planned_for: tuple[int, ...] = ()  # the targets ``plan`` was made for (() if it waits)

    @classmethod
    def start(
        cls, job: Job, pos: int, carrying: bool, delivered: bool, plan: Trajectory
    ) -> RobotState:
        """A robot on its job: idle once delivered, else aiming at its job's waypoints
        with ``plan`` made for them."""
        wps = _waypoints(job, carrying, delivered)
        purpose = Purpose.IDLE if delivered else Purpose.JOB
        return cls(pos, carrying, delivered, plan, purpose, wps, planned_for=wps)


@dataclass(slots=True)
class StepScratch:
    """What one engine step produces besides the state: its events (for the trace) and
    the robots whose plan changed (the recorder writes their plans). The engine makes a
    fresh one at the start of every step (`vah.sim.step`) and hands it to the fleet as
    ``Fleet.step``; methods and the planning service only append to it."""

    events: list[dict] = field(default_factory=list)
    changed: set[int] = field(default_factory=set)


@dataclass
class Fleet:
    """The world-wide state of one run beside one `RobotState` per robot (``robots``)."""

    grid: Grid
    vis: Visibility
    jobs: tuple[Job, ...]
    t: int
    robots: list[RobotState]
    X: frozenset[int] = frozenset()
    Xt: set[int] = field(default_factory=set)
    seen_at: dict[int, int] = field(default_factory=dict)
    t_H: int | None = None
    trusted: list[Trajectory] = field(default_factory=list)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    guard_claims: bool = True
    snapshot: frozenset[int] = frozenset()
    # the current step's scratch, replaced by the engine every step (`StepScratch`)
    step: StepScratch = field(default_factory=StepScratch)
    stale: set[int] = field(default_factory=set)  # robots whose replan failed; retried each step
    # the engine's replan of every mover after a guard wait: failures in a row, and the
    # step before which it is not tried again (vah.sim.engine, GUARD_BACKOFF)
    guard_fails: int = 0
    guard_retry_at: int = 0
    counters: dict[str, int] = field(default_factory=dict)
    # a safe trajectory is replaced only by one with fewer moves, arriving no later
    keep_safe: bool = True
    # among equally good replans, the one following the old trajectory longest
    prefer_prefix: bool = True
    adapt_slack: int = 0  # lazy Adapt: moves an Adapt detour may cost over the best to start later
    # other robots replanned lazily along their trusted trajectory
    lazy: set[int] = field(default_factory=set)
    extra: dict = field(default_factory=dict)  # method-specific record for the trace
    # lazy robots: provisional detour on the static map, gamma_i reserved (VAH.ghost)
    ghost_lazy: bool = False
    # robots whose reservation is gamma_i, not their plan
    ghost: set[int] = field(default_factory=set)
    # a lazy robot's replan following gamma_i longer replaces a safe one (VAH.lazy_replan)
    lazy_deeper: bool = False
    # search weight of every plan (`plan_path`): 1 is the exact planner, > 1 the bounded
    # one that large fleets use (RunConfig.planner, docs/semantics.md "Planner for large fleets")
    plan_weight: float = 1.0
    # large fleets: VAH's E0 re-examines only the movers a scan can concern (VAH._concerned;
    # RunConfig.replans, docs/semantics.md "Planner for large fleets")
    local_replans: bool = False
    # the trace keeps V's input records whole (else their digest; RunConfig.record_inputs)
    full_inputs: bool = True
    # partly true claims (docs/semantics.md): the claimed cells that are real obstacles
    # from t_H on, and those observed so far (walls for every robot, in every belief)
    real: frozenset[int] = frozenset()
    known_real: frozenset[int] = frozenset()
    _xt_frozen: frozenset[int] | None = None
    _regions: dict = field(default_factory=dict)  # walls -> [labels, labels as a list or None]
    _parked_memo: tuple | None = None
    _wpk_memo: tuple | None = None
    # the reservation table kept across steps (`table`): robot j holds _src[j] in it
    _table: ReservationTable | None = None
    _src: list[Trajectory | None] = field(default_factory=list)
    # parts of V's input records that repeat from call to call (`vah.methods.vah.build_record`)
    _record_memo: dict = field(default_factory=dict)
    # (X_t, the cells that see a cell of it): `vah.sim.engine.scan` looks only there
    _seers: tuple[frozenset[int], frozenset[int]] | None = None
    # robot -> (its plan, the plan's running count of moves): `moves_left`
    _moves_memo: dict[int, tuple[Trajectory, list[int]]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for k in ("guard_waits", "replans", "plan_calls", "plan_failures"):
            self.counters.setdefault(k, 0)

    @property
    def n(self) -> int:
        return len(self.jobs)

    def positions(self) -> list[int]:
        """p_i(t) of every robot, in robot order."""
        return [r.pos for r in self.robots]

    def all_delivered(self) -> bool:
        """J_t is empty."""
        return all(r.delivered for r in self.robots)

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
            if self.real and not self.real.isdisjoint(cells):
                new = (self.real & cells) - self.known_real
                if new:  # an observed real cell is a wall for every robot from now on
                    self.known_real = self.known_real | new
                    self.log("real_observed", cells=[list(self.grid.cell(c)) for c in sorted(new)])

    def walls(self, i: int) -> frozenset[int]:
        """F \\ F_i^plan for robot i."""
        b = self.robots[i].belief
        if b == ORACLE:
            return self.real
        if b == TRUTH:
            w: frozenset[int] = frozenset()
        elif b == CLAIM:
            w = self.X
        elif b == UNRESOLVED:
            w = self.unresolved()
        else:
            w = self.snapshot & self.X
        return w | self.known_real if self.known_real else w

    def guard_blocked(self, i: int, c: int) -> bool:
        """May robot i not enter c now? (SPEC.md / Execution and the safety guard; a real
        obstacle is truly occupied, observed or not)"""
        return (self.guard_claims and c in self.Xt) or c in self.walls(i) or c in self.real

    # -- jobs ----------------------------------------------------------------------
    def job_waypoints(self, i: int) -> tuple[int, ...]:
        r = self.robots[i]
        if r.delivered:
            return ()
        j = self.jobs[i]
        return (j.dropoff,) if r.carrying else (j.pickup, j.dropoff)

    def job_table(self) -> dict[int, tuple[int, ...]]:
        """{i: `job_waypoints` (i)} for every active robot (i in `active`), in one pass
        (V's record asks it at every call)."""
        return {
            i: (j.dropoff,) if r.carrying else (j.pickup, j.dropoff)
            for i, (r, j) in enumerate(zip(self.robots, self.jobs, strict=True))
            if not r.delivered
        }

    def active(self) -> list[int]:
        """Robots whose job is not yet delivered (J_t)."""
        return [i for i, r in enumerate(self.robots) if not r.delivered]

    def set_target(self, i: int, purpose: Purpose, targets: tuple[int, ...] = ()) -> None:
        """Give robot i a purpose; a stand-off is visited on the way to its job when
        the job is reachable from there (the scan on arrival resolves the watch, and the
        robot is replanned then), else the trajectory ends on the stand-off."""
        r = self.robots[i]
        r.purpose = purpose
        if purpose == JOB:
            targets = self.job_waypoints(i)
        elif purpose == STANDOFF and targets and not r.delivered:
            job = self.job_waypoints(i)
            if self.reachable(i, targets + job):
                targets = targets + job
        r.targets = targets
        if purpose in (IDLE, WAIT) or not targets:
            p = r.plan
            # a robot already waiting on its cell keeps its trajectory object (the same
            # from t: the table and the records' memos see no change; E3 rests hundreds)
            if p.end > self.t or p.cells[-1] != r.pos:
                r.plan = Trajectory.wait(self.t, r.pos)
            r.planned_for = ()
            self.step.changed.add(i)  # (the trace records its wait, as before)

    # -- planning ------------------------------------------------------------------
    def _wait(self, i: int) -> None:
        r = self.robots[i]
        if r.plan.suffix(self.t).cells != (r.pos,):
            r.plan = Trajectory.wait(self.t, r.pos)
            self.step.changed.add(i)
        r.planned_for = ()

    def stall(self, i: int) -> None:
        """Robot i waits in place this step (nobody could be planned: the engine's last
        resort after a guard wait); it stays stale and is retried next step."""
        r = self.robots[i]
        r.plan = r.plan.wait(self.t, r.pos)
        self.step.changed.add(i)

    def keep_for_job(self, i: int) -> None:
        """Robot i keeps its trajectory, now serving its job (an on-path verifier
        walking to its stand-off on gamma_i): purpose JOB, targets and ``planned_for``
        its job's waypoints."""
        r = self.robots[i]
        r.purpose = JOB
        r.targets = r.planned_for = self.job_waypoints(i)

    def _has_errand(self, i: int) -> bool:
        r = self.robots[i]
        return r.purpose not in (IDLE, WAIT) and bool(r.targets)

    def replan(
        self, robots: list[int], every_order: bool = False, max_orders: int | None = None
    ) -> None:
        """Plan ``robots`` together, in this priority order, from (p_i(t), t) against
        every other robot's current trajectory, reserved first (paper, Execution with the
        Shared Planner): prioritized planning with its order retries. Robots with nothing
        to reach wait in place. Raises `PlanFailure`, every trajectory left as it was.
        The batch step of the planning service (`plan`); called directly only for a
        whole-fleet batch (`replan_all`, the engine's replan of every mover).

        The orders left once a robot fails against the others' trajectories alone are
        not planned (they cannot succeed; `plan_fleet`'s ``stop_when_doomed``): same
        plans, same RNG, only the failure's message names that robot. ``every_order``
        plans them all, for a caller that reports the message (an infeasible run).
        ``max_orders`` plans at most that many orders (`plan_fleet`; same RNG)."""
        t = self.t
        todo = self._errands_of(robots)
        if not todo:
            return
        table = self.table()  # every robot's reservation; the batch's are released
        src = self._src
        # A batch of most of the fleet (the engine's replan of every mover) is planned
        # in a new table of the others' trajectories, which replaces the fleet's table
        # only if it succeeds: releasing the batch and reserving it back after a failure
        # cost more. Both tables answer alike for times >= t (docs/semantics.md).
        batch = set(todo)
        fresh = None
        if _fresh_is_cheaper(
            sum(len(tr.cells) for j, tr in enumerate(src) if j not in batch and tr is not None),
            sum(len(tr.cells) for j, tr in enumerate(src) if j in batch and tr is not None),
        ):
            fresh = ReservationTable(self.grid.size)
            for j, tr in enumerate(src):
                if j not in batch and tr is not None:
                    fresh.reserve(tr)
            fresh.set_floor(t)
        reqs = []
        for i in todo:
            held = src[i]
            assert held is not None  # every robot is in the table
            if fresh is None:
                table.release(held)
            ref, slack = self._reference(i)
            reqs.append(
                Request(
                    i,
                    self.robots[i].pos,
                    t,
                    self.robots[i].targets,
                    self.walls(i),
                    ref,
                    slack,
                    self._ghost_of(i, ref, slack),
                )
            )
        self.counters["plan_calls"] += 1
        ghosted: set[int] = set()
        try:
            out = plan_fleet(
                self.grid,
                reqs,
                rng=self.rng,
                ghosted=ghosted,
                weight=self.plan_weight,
                table=table if fresh is None else fresh,
                stop_when_doomed=not every_order,
                max_orders=max_orders,
            )
        except PlanFailure:
            self.counters["plan_failures"] += 1
            if fresh is None:
                for i in todo:
                    held = src[i]
                    assert held is not None
                    table.reserve(held)
            raise
        if fresh is not None:
            self._table = fresh  # the others' trajectories and the batch's new ones
        self.counters["replans"] += len(out)
        for rq in reqs:
            i = rq.robot
            tr = out[i]
            r = self.robots[i]
            r.plan = tr
            r.planned_for = r.targets
            self.step.changed.add(i)
            if i in ghosted:
                assert rq.ghost is not None
                src[i] = rq.ghost  # what plan_fleet reserved for it
                self.ghost.add(i)
            else:
                src[i] = tr
                self.ghost.discard(i)

    def skip_replan(self, robots: list[int]) -> None:
        """What a `replan` of ``robots`` that fails in every order leaves, without
        planning it: the robots with nothing to reach wait in place and the run's RNG
        advances as the failed orders would (`draw_failed_orders`); every other
        trajectory stays. The engine's backoff skips a replan of every mover so."""
        draw_failed_orders(self.rng, len(self._errands_of(robots)))

    def _errands_of(self, robots: list[int]) -> list[int]:
        """The robots of a `replan` batch with something to reach; the others wait in
        place from t (one loop for `replan` and `skip_replan`, which must leave the same)."""
        t = self.t
        todo = []
        for i in robots:
            if self._has_errand(i):
                todo.append(i)
            else:
                r = self.robots[i]
                r.plan = Trajectory.wait(t, r.pos)
                r.planned_for = ()
                self.step.changed.add(i)
        return todo

    def replan_all(self, robots: list[int]) -> None:
        """`replan` of a whole fleet (t = 0, Naive Replan at t_H). Prioritized planning is
        incomplete: with the bounded planner of large fleets (``plan_weight`` > 1) a
        batch that fails in every order falls back to `plan` (one robot at a time
        against the others' trajectories; a robot that finds none waits, is marked
        stale and is retried every step), so the run goes on with valid plans; the
        exact planner raises `PlanFailure` as before (docs/semantics.md)."""
        exact = self.plan_weight == 1.0
        try:
            self.replan(robots, every_order=exact)  # the exact planner's failure is reported
        except PlanFailure:
            if exact:
                raise
            self.counters["fallback_plans"] = self.counters.get("fallback_plans", 0) + 1
            todo = [i for i in robots if self._has_errand(i)]  # the others wait already
            self._one_at_a_time(todo, set(todo))  # not the failed batch again

    def parked(self) -> list[int]:
        """Idle robots parked where they stand (obstacles for reachability, SPEC.md)."""
        return [i for i, r in enumerate(self.robots) if r.purpose == IDLE]

    def regions(self, walls: frozenset[int]) -> np.ndarray:
        """4-connected component labels of F minus ``walls`` (0 on walls), one labelling
        shared by every reachability question with the same walls."""
        return self._region_entry(walls)[0]

    def _region_entry(self, walls: frozenset[int]) -> list:
        """``walls``' cache entry: [labels, the labels as a list once `_region_list` asks]."""
        cache = self._regions
        got = cache.get(walls)
        if got is None:
            g = self.grid
            free = np.frombuffer(g.blocked, dtype=np.uint8) == 0
            if walls:
                free = free.copy()
                free[np.fromiter(walls, dtype=np.int64, count=len(walls))] = False
            lab = morph.label(free.reshape(g.height, g.width))[0].ravel()
            if len(cache) >= 16:
                cache.pop(next(iter(cache)))
            got = cache[walls] = [lab, None]
        return got

    def moves_left(self, i: int) -> int:
        """``robots[i].plan.suffix(t).moves()`` at the fleet's t, from the plan's running
        count of moves, made once per plan (VAH asks it of every mover at every scan)."""
        plan = self.robots[i].plan
        m = self._moves_memo.get(i)
        if m is None or m[0] is not plan:
            c = plan.cells
            m = self._moves_memo[i] = (plan, list(accumulate(map(ne, c, c[1:]), initial=0)))
        cum = m[1]
        k = self.t - plan.t0
        if k <= 0:
            return cum[-1]
        return cum[-1] - cum[k] if k < len(cum) else 0

    def parked_cells(self) -> frozenset[int]:
        # asked once per robot per step (reachability): the same object while the parked
        # robots' cells are (the labelling caches downstream hit by identity)
        key = [r.pos for r in self.robots if r.purpose == IDLE]
        m = self._parked_memo
        if m is not None and m[0] == key:
            return m[1]
        pk = frozenset(key)
        self._parked_memo = (key, pk)
        return pk

    def _with_parked(self, walls: frozenset[int], pk: frozenset[int]) -> frozenset[int]:
        """walls | pk, the same object while both are (so the labelling cache hits by identity)."""
        m = self._wpk_memo
        if m is not None and m[0] is walls and m[1] is pk:
            return m[2]
        w = walls | pk if pk else walls
        self._wpk_memo = (walls, pk, w)
        return w

    def reachable(
        self,
        i: int,
        targets: tuple[int, ...] | None = None,
        walls: frozenset[int] | None = None,
        parked: frozenset[int] | None = None,
    ) -> bool:
        """Can robot i reach its targets in order, with its walls and parked robots blocked?
        (The grid is undirected: one component labelling answers it for every robot.)
        ``parked``: `parked_cells()` when the caller already has it (a loop over robots
        that moves none: each call would rebuild its key from every robot)."""
        targets = self.robots[i].targets if targets is None else targets
        walls = self.walls(i) if walls is None else walls
        if not targets:
            return True
        pk = self.parked_cells() if parked is None else parked
        at = self.robots[i].pos
        if at not in pk:
            lab = self.regions(self._with_parked(walls, pk))
            r = lab[at]
            return bool(r) and all(lab[g] == r for g in targets)
        pk = pk - {at}
        w = walls | pk if pk else walls
        for g in targets:
            if self.grid.distances(g, w)[at] >= INF:
                return False
            at = g
        return True

    def unreachable(
        self,
        asks: Iterable[tuple[int, tuple[int, ...]]],
        walls: frozenset[int],
        parked: frozenset[int] | None = None,
    ) -> list[int]:
        """The robots i of ``asks`` ((i, targets) pairs) for which `reachable` (i, targets,
        ``walls``, ``parked``) is false, in order: one labelling read for all of them (VAH
        asks it of every active robot at every step)."""
        pk = self.parked_cells() if parked is None else parked
        robots = self.robots
        lab = None
        out = []
        for i, targets in asks:
            if not targets:
                continue
            at = robots[i].pos
            if at in pk:
                if not self.reachable(i, targets, walls, pk):
                    out.append(i)
                continue
            if lab is None:
                lab = self._region_list(self._with_parked(walls, pk))
            r = lab[at]
            if not r:
                out.append(i)
                continue
            for g in targets:
                if lab[g] != r:
                    out.append(i)
                    break
        return out

    def _region_list(self, walls: frozenset[int]) -> list[int]:
        """`regions` (walls) as a list, kept in its cache entry: `unreachable` reads a label
        per robot and target, and a list item costs less than an array's."""
        got = self._region_entry(walls)
        if got[1] is None:
            got[1] = got[0].tolist()
        return got[1]

    def plan(self, robots: list[int], fresh: Iterable[int] = ()) -> list[int]:
        """The planning service every method and the engine use (docs/semantics.md,
        "Planning"); this docstring is its contract. Returns the robots that wait
        because their targets are unreachable.

        Entry points: `plan` (this), `replan` (one prioritized batch; raises on failure)
        and `replan_all` (a whole-fleet batch with the bounded planner's fallback). Only
        they, `set_target`, `stall` (waits in place) and `skip_replan` (what a failed
        `replan` leaves) write a robot's ``plan`` and ``planned_for``; methods choose
        purposes, targets and the order, never cells.

        - Robots not in ``robots`` keep their trajectories; they are reserved first.
        - A robot with nothing to reach (idle, waiting, no targets) waits in place; so
          does one whose targets are unreachable in F_i^plan with parked robots as walls.
        - Robots whose trajectory no longer serves them -- listed in ``fresh``, targets
          changed, or a failed replan earlier (stale) -- are planned together in the given
          order by prioritized planning (`replan`; with the bounded planner of large
          fleets in at most ``BATCH_ORDERS`` orders). If that fails they are planned one
          at a time below instead.
        - The others, then any fresh robot the batch could not plan, are replanned one at
          a time against everyone else's current trajectory (an incremental reservation
          table: release one, plan, reserve). A safe trajectory (inside F_i^plan) is kept
          unless the new one has fewer moves and arrives no later (``keep_safe``); a
          fresh robot that still finds no trajectory keeps its old one and is marked
          stale, retried at the next step (the guard covers the old one meanwhile).
        - Among equally good trajectories, the one that follows the old one longest is
          taken (``prefer_prefix``, `vah.planning.keep_prefix`).
        - Order: ``robots`` as given is the priority order (VAH: verifiers first);
          every robot's reservation is what `reserved` says (its plan, or gamma_i for a
          ghosted lazy robot), kept in one table across calls (`table`).
        - Every robot whose plan changed is added to ``step.changed`` (the recorder
          writes its new plan into the trace).
        """
        fresh = set(fresh) | self.stale
        blocked: list[int] = []
        go: list[int] = []
        pk = self.parked_cells()  # waits below change plans, never cells or purposes
        for i in robots:
            if not self._has_errand(i):
                self._wait(i)
            elif not self.reachable(i, parked=pk):
                blocked.append(i)
                self._wait(i)
                self.stale.discard(i)
            else:
                go.append(i)
        rs = self.robots
        batch = [i for i in go if i in fresh or rs[i].planned_for != rs[i].targets]
        alone = [i for i in go if i not in batch]
        must: set[int] = set()
        if batch:
            try:
                # the bounded planner (large fleets) tries at most BATCH_ORDERS orders
                bounded = self.plan_weight != 1.0
                self.replan(batch, max_orders=BATCH_ORDERS if bounded else None)
                self.stale.difference_update(batch)
            except PlanFailure:
                must = set(batch)
                alone = batch + alone  # one at a time, each against the others' plans
        if alone:
            self._one_at_a_time(alone, must)
        return blocked

    def table(self) -> ReservationTable:
        """Every robot's `reserved` trajectory, in one table kept across steps and calls:
        only robots whose trajectory object changed since are released and reserved
        again (O(N) identity checks, not an O(N * T) rebuild). Whole trajectories are
        reserved, their past included; ``set_floor(t)`` makes every answer for times
        >= t the one a table of their suffixes from t gives."""
        tb = self._table
        if tb is None:
            tb = self._table = ReservationTable(self.grid.size)
            self._src = [None] * self.n
        tb.set_floor(self.t)
        src = self._src
        ghost = self.ghost  # (only a ghost's source is other than its plan)
        changed = [
            (j, s)
            for j, r, old in zip(range(self.n), self.robots, src, strict=True)
            if (s := self._reserved_src(j) if j in ghost else r.plan) is not old
        ]
        for j, s in changed:  # in robot order, as one pass would
            old = src[j]
            if old is not None:
                tb.release(old)
            tb.reserve(s)
            src[j] = s
        return tb

    def _one_at_a_time(self, robots: list[int], must: set[int]) -> None:
        t = self.t
        table = self.table()
        res = self._src
        for i in robots:
            r = self.robots[i]
            cur = r.plan.suffix(t)
            walls = self.walls(i)
            if (
                self._keepable(i, cur, must)
                and cur.moves() <= self._fewest_moves(i, walls, cur.moves())
                and not (self.lazy_deeper and self._lazy_behind(i, cur))
            ):
                continue  # kept: no trajectory has fewer moves than this safe one
            held = res[i]
            assert held is not None  # every robot is in the table
            table.release(held)
            self.counters["plan_calls"] += 1
            w = self.plan_weight
            tr = plan_path(self.grid, r.pos, t, r.targets, table, walls, weight=w)
            if tr is None and r.purpose == STANDOFF and len(r.targets) > 1:
                # the job behind the stand-off is blocked for now (a robot waits on a
                # station, say): go and look first; the robot is replanned on arrival
                u = r.standoff
                r.targets = (u,) if u in r.targets else r.targets[:1]
                tr = plan_path(self.grid, r.pos, t, r.targets, table, walls, weight=w)
            if tr is None:
                if i in must or r.planned_for != r.targets:
                    self.stale.add(i)
                    self.counters["plan_failures"] += 1
                table.reserve(held)
                continue
            self.counters["replans"] += 1
            self.stale.discard(i)
            better = not self._keepable(i, cur, must) or (
                tr.moves() < cur.moves() and tr.end <= cur.end
            )
            g = None
            if self.prefer_prefix:  # same arrival and moves as tr: decided after the keep test
                ref, slack = self._reference(i, cur)
                if not better and not (slack and self.lazy_deeper):
                    table.reserve(held)
                    continue  # never make a safe robot worse: keep its trajectory
                if not better and _shared(cur.cells, ref) >= _first_wall(
                    ref, walls, self.grid.blocked
                ):
                    # cur (safe) follows gamma_i up to its first wall: what keep_prefix
                    # gives avoids the walls too, so it would not follow it longer
                    table.reserve(held)
                    continue
                g = self._ghost_of(i, ref, slack)
                tr = keep_prefix(
                    self.grid,
                    ref,
                    t,
                    r.targets,
                    table,
                    walls,
                    tr,
                    slack,
                    ghost=g is not None,
                    weight=w,
                )
                if not better and _shared(tr.cells, ref) <= _shared(cur.cells, ref):
                    table.reserve(held)
                    continue  # a lazy robot takes a replan only to follow gamma_i longer
            elif not better:
                table.reserve(held)
                continue
            if g is not None and (tr == g or not table.free_along(g)):
                g = None
            if tr == cur:
                tr = r.plan  # the same from t: the object the table's sync knows
            # gamma_i whole for a ghost: the same from t as g, the object `reserved` names
            new = self.trusted[i] if g is not None else tr
            table.reserve(new)
            res[i] = new
            if tr is not r.plan:
                r.plan = tr
                self.step.changed.add(i)
            r.planned_for = r.targets
            if g is not None:
                self.ghost.add(i)
            else:
                self.ghost.discard(i)

    def on_trusted(self, i: int) -> bool:
        """Is robot i where gamma_i is at t, with the same job progress (a robot that
        missed its pickup but stands where gamma_i is after it is not on gamma_i)?"""
        tr, t, r = self.trusted[i], self.t, self.robots[i]
        if tr.end < t or tr.at(t) != r.pos:
            return False
        if r.delivered:
            return True
        visited = self.jobs[i].pickup in tr.cells[: t - tr.t0 + 1]
        return visited == r.carrying

    def _lazy_behind(self, i: int, cur: Trajectory) -> bool:
        """Is robot i replanned lazily along gamma_i and has ``cur`` left it already
        (a replan may follow it longer now that cells are resolved)?"""
        ref, slack = self._reference(i, cur)
        return bool(slack) and _shared(cur.cells, ref) < len(ref)

    def reserved(self, j: int) -> Trajectory:
        """What robot j holds in the others' reservation table from t: its plan, or,
        for a lazy robot whose provisional detour was planned on the static map and
        that is still on gamma_j, gamma_j (it expects the claim to be false; should
        the detour be taken, the safety guard and a replan resolve any conflict)."""
        return self._reserved_src(j).suffix(self.t)

    def _reserved_src(self, j: int) -> Trajectory:
        """The whole trajectory whose suffix from t is `reserved` (j): the plan object
        itself or gamma_j, so the kept table (`table`) can tell a change by identity."""
        mine = self.robots[j].plan
        if j in self.ghost:
            t = self.t
            tr = self.trusted[j]
            if (
                self.on_trusted(j)
                and tr.end > t
                and mine.end > t
                and mine.at(t + 1) == tr.at(t + 1)
            ):
                return tr
            self.ghost.discard(j)  # it left gamma_j (or waits): its plan is what it does
        return mine

    def _ghost_of(self, i: int, ref: tuple[int, ...], slack: int) -> Trajectory | None:
        """gamma_i from t when robot i is replanned lazily along it (``ghost_lazy``): a
        slack from `_reference` means ``ref`` is gamma_i from t, the robot on it."""
        if self.ghost_lazy and slack:
            return self.trusted[i].suffix(self.t)
        return None

    def _reference(self, i: int, cur: Trajectory | None = None) -> tuple[tuple[int, ...], int]:
        """The trajectory a replan of robot i should follow longest, and by how many
        moves it may be worse than the best to do so: the current one at no cost; for
        an Adapt robot still on its trusted trajectory, that trajectory with
        ``adapt_slack`` (a lazy, provisional detour: with rho = 2 the robot usually
        sees the claimed cell itself before the detour would start)."""
        if not self.prefer_prefix:
            return (), 0
        t = self.t
        lazy = i in self.lazy or self.robots[i].role == Role.ADAPT
        if self.adapt_slack and self.trusted and lazy and self.on_trusted(i):
            return self.trusted[i].suffix(t).cells, self.adapt_slack
        return (cur or self.robots[i].plan.suffix(t)).cells, 0

    def _keepable(self, i: int, cur: Trajectory, must: set[int]) -> bool:
        """May robot i keep ``cur`` (``keep_safe``): it still serves its targets, stays in
        F_i^plan, and the robot is not one that must get a new trajectory?"""
        r = self.robots[i]
        return self.keep_safe and i not in must and r.planned_for == r.targets and self.safe(i, cur)

    def _fewest_moves(self, i: int, walls: frozenset[int], at_most: int | None = None) -> int:
        """A lower bound on the moves of any trajectory of robot i: its static shortest
        route through its targets in F minus ``walls``. With ``at_most``, the wall-free
        route's length (a lower bound of that, from cached maps, no search) is returned
        as soon as it reaches ``at_most``: `_one_at_a_time` only asks whether the
        robot's trajectory has at most that many moves, and gets the same answer."""
        g, r = self.grid, self.robots[i]
        if at_most is not None:
            free = sum(wall_free_legs(g, r.pos, r.targets))
            if free >= at_most:
                return free  # <= the exact bound, and already >= at_most
        at, total = r.pos, 0
        for tg in r.targets:
            d = g.distance(at, tg, walls)  # no BFS map for walls that change every step
            if d >= INF:
                return INF
            total, at = total + d, tg
        return total

    def safe(self, i: int, tr: Trajectory) -> bool:
        """Does ``tr`` stay inside robot i's traversable set F_i^plan?"""
        w = self.walls(i)
        return not w or w.isdisjoint(tr.cells)

    def log(self, kind: str, **data) -> None:
        self.step.events.append({"type": kind, "t": self.t, **data})


class Controller(Protocol):
    """A method's decisions over one run (paper, Baselines and Methodology)."""

    def begin(self, fleet: Fleet) -> None:
        """At t_H, after the initial scan: set roles, beliefs and plans."""

    def update(self, fleet: Fleet, seen: frozenset[int]) -> None:
        """After each step's scans; ``seen`` = S_t intersected with X_{t-1}."""

    def finished(self, fleet: Fleet) -> bool:
        """True when the method has nothing left to do once every job is delivered."""

    # Optional (repeated claims): ``on_claim(fleet, cells, t)`` is called by the
    # engine after a later claim's cells joined X and X_t at step t and every robot scanned
    # (`vah.sim.add_claim`); a method without it is left to the safety guard.
