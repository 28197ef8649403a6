"""The discrete-time engine (paper, Problem Formulation; SPEC.md / Execution and the safety guard).

Each step: every robot takes the next cell of its trajectory or waits; the safety
guard turns any unsafe step into a wait (non-adjacent move, a truly occupied cell,
a cell the robot's method treats as blocked, any unresolved claimed cell unless
the method is Nominal, a vertex or a swap conflict) and the waiting robots are
replanned; pickups and deliveries are applied; every robot scans and the evidence
is committed to X_t; then the method updates. With repeated claims a
later claim is added after the update of its step: X, X_t and the real cells grow,
every robot scans, and the method's ``on_claim`` reacts (`add_claim`). A run ends when
every job is delivered and the method has nothing left to do.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from vah import native
from vah.claims.clusters import Cluster
from vah.errors import PlanningError
from vah.methods.base import IDLE, Controller, Fleet, StepScratch

StepHook = Callable[[Fleet], object]  # what it returns is ignored
_native: Any = native.load("vah.sim._step")

REAL_OBSTACLE = "real obstacle"


@dataclass(frozen=True)
class NewClaim:
    """A later claim of repeated claims: its new cells, those of them that
    are real obstacles from now on, and its clusters (ids after the earlier ones)."""

    cells: frozenset[int]
    real: frozenset[int]
    clusters: tuple[Cluster, ...]


#: Asked after every step: the claim injected at this step, or None.
ClaimSource = Callable[[Fleet], NewClaim | None]


def add_claim(fleet: Fleet, controller: Controller, new: NewClaim) -> frozenset[int]:
    """Inject a later claim at ``fleet.t``: X, X_t and the real cells grow, the claim is
    logged, every robot scans (as at t_H, before any decision) and the method reacts
    through its optional ``on_claim(fleet, cells, t)``; a method without one is left to
    the safety guard. Observed real cells are walls for every robot. Returns the scan."""
    fleet.X = fleet.X | new.cells
    fleet.Xt |= new.cells
    fleet._xt_frozen = None
    if new.real:
        fleet.real = fleet.real | new.real
    fleet.extra["clusters"] = [*fleet.extra.get("clusters", []), *new.clusters]
    fleet.log("claim", cells=len(new.cells), clusters=len(new.clusters))
    seen = scan(fleet)
    hook = getattr(controller, "on_claim", None)
    if hook is not None:
        hook(fleet, new.cells, fleet.t)
    avoid_real(fleet)
    return seen


def scan(fleet: Fleet) -> frozenset[int]:
    """Every robot observes; returns S_t intersected with X_{t-1} and commits it."""
    if not fleet.Xt:
        return frozenset()
    xt = fleet.Xt
    vis = fleet.vis
    seen_sets = vis.seen_sets
    # only a robot on a cell that sees a cell of X_t sees one: those cells are found
    # once per X_t (its cells' seen_by), not by a scan of every robot's view each step
    xf = fleet.unresolved()
    memo = fleet._seers
    if memo is None or memo[0] is not xf:
        seers: set[int] = set()
        for c in xf:
            seers.update(vis.seen_by[c])
        memo = fleet._seers = (xf, frozenset(seers))
    seers_f = memo[1]
    seen: set[int] = set()
    for r in fleet.robots:
        if r.pos in seers_f:
            seen |= seen_sets[r.pos] & xt
    fleet.resolve(seen)
    return frozenset(seen)


def _stopped_by_guard(fleet: Fleet, i: int, c: int, nx: int) -> str | None:
    """Why the guard keeps robot i on c instead of moving to nx (None: it may move)."""
    if nx not in fleet.grid.neighbours[c]:
        return "not a 4-connected move"
    if fleet.guard_blocked(i, nx):
        if nx in fleet.Xt and (fleet.guard_claims or nx not in fleet.real):
            return "unresolved claimed cell"
        if nx in fleet.real and nx not in fleet.walls(i):
            return REAL_OBSTACLE  # truly occupied, not yet observed by it
        return "blocked in its belief"
    return None


def _guarded_moves(fleet: Fleet) -> tuple[list[int], dict[int, str]]:
    """Every robot's cell at t + 1: its plan's, unless the guard stops it (a move that is
    not 4-connected, into a cell blocked for it, onto a cell another robot takes, or a
    swap: it waits). Returns the cells and why each stopped robot waits."""
    t, grid, robots = fleet.t, fleet.grid, fleet.robots
    # `Fleet.guard_blocked` can hold only on a claimed or real cell (every belief's walls
    # lie in X and the real cells): the others are not asked
    X, Xt, real, kr = fleet.X, fleet.Xt, fleet.real, fleet.known_real
    why: dict[int, str] = {}
    if _native is not None:  # the same loops in C (`_step.c`)
        pos, want, odd = _native.plan_moves(robots, t + 1, grid.neighbours, (X, Xt, real, kr))
        for i in odd:
            y = _stopped_by_guard(fleet, i, pos[i], want[i])
            if y is not None:
                why[i] = y
                want[i] = pos[i]
        for k in _native.settle(want, pos, grid.size):
            why[k] = "conflict"
        return want, why
    pos = [r.pos for r in robots]
    want = []  # p_i's plan at t + 1 (`Trajectory.at`, inlined: every robot, every step)
    t1 = t + 1
    for r in robots:
        plan = r.plan
        cells, k = plan.cells, t1 - plan.t0
        want.append(cells[0] if k <= 0 else cells[-1] if k >= len(cells) else cells[k])
    nbs = grid.neighbours
    movers = []
    for i, nx in enumerate(want):
        c = pos[i]
        if nx == c:
            continue
        if nx not in nbs[c] or nx in X or nx in Xt or nx in real or nx in kr:
            y = _stopped_by_guard(fleet, i, c, nx)
            if y is not None:
                why[i] = y
                want[i] = c
                continue
        movers.append(i)
    at = {c: i for i, c in enumerate(pos)}
    while True:
        bad: set[int] = set()
        if len(set(want)) < len(want):  # (most steps: no two robots want one cell)
            holder: dict[int, int] = {}
            for i, nx in enumerate(want):
                j = holder.get(nx)
                if j is None:
                    holder[nx] = i
                    continue
                # two robots on one cell at t + 1: whoever moves there waits
                for k in (i, j):
                    if want[k] != pos[k]:
                        bad.add(k)
        movers = [i for i in movers if want[i] != pos[i]]  # ascending, as a scan of all
        for i in movers:
            j = at.get(want[i])
            if j is not None and j != i and want[j] == pos[i]:
                bad.update((i, j))  # a swap
        if not bad:
            return want, why
        for k in bad:
            if want[k] != pos[k]:
                why.setdefault(k, "conflict")
                want[k] = pos[k]


def step(fleet: Fleet, controller: Controller) -> None:
    """Advance one time step (moves, guard, jobs, scans, method update)."""
    fleet.step = StepScratch()  # this step's events and changed plans, read by the recorder
    if fleet.stale:
        _retry_stale(fleet)
    want, why = _guarded_moves(fleet)
    fleet.t += 1
    t = fleet.t
    robots = fleet.robots
    for r, p in zip(robots, want, strict=True):
        r.pos = p
    for i, (r, j, p) in enumerate(zip(robots, fleet.jobs, want, strict=True)):
        if r.delivered:
            continue
        if not r.carrying and p == j.pickup:
            r.carrying = True
            # the pickup is behind it now: later replans aim at the rest only
            if r.targets and r.targets[0] == j.pickup:
                r.targets = r.targets[1:]
                if r.planned_for and r.planned_for[0] == j.pickup:
                    r.planned_for = r.planned_for[1:]
        tg = r.targets
        if r.carrying and p == j.dropoff and tg and tg[-1] == j.dropoff and t >= r.plan.end:
            r.delivered = True
            fleet.set_target(i, IDLE)
            fleet.log("delivered", robot=i)
    if why:
        fleet.counters["guard_waits"] += len(why)
        for i, reason in sorted(why.items()):
            fleet.log("guard_wait", robot=i, reason=reason)
    seen = scan(fleet)
    if fleet.real and why:
        # a robot stopped by a real obstacle it had not observed (rho = 0) learns it by contact
        touch = {robots[i].plan.at(t) for i, y in why.items() if y == REAL_OBSTACLE} & fleet.Xt
        if touch:
            fleet.resolve(touch)
            seen = seen | frozenset(touch)
    if why:
        _replan_after_guard(fleet, sorted(why))
    controller.update(fleet, seen)
    avoid_real(fleet)


def avoid_real(fleet: Fleet) -> None:
    """Every robot whose trajectory still enters an observed real obstacle is replanned
    at once, whatever its method (an observed real cell is a wall for every robot;
    docs/semantics.md, "Partly true claims"). Nothing happens while none is observed."""
    kr = fleet.known_real
    if not kr:
        return
    t = fleet.t
    hit = [i for i, r in enumerate(fleet.robots) if not kr.isdisjoint(r.plan.suffix(t).cells[1:])]
    if hit:
        fleet.plan(hit, fresh=hit)


# Orders the replan of every mover tries: the movers' index order, then the failing robot
# first; the random orders after them are drawn but not planned (docs/semantics.md).
GUARD_ORDERS = 2
# After k failed replans of every mover in a row the next is tried no sooner than
# min(2^k, GUARD_BACKOFF) steps later; a skipped one is left as a failed one leaves
# things (`Fleet.skip_replan`). With 1000 robots on the large map 31 of 33 failed, and
# with a cap of 16 steps one still failed every 16 steps (5 s each) after the claim.
GUARD_BACKOFF = 256


def _replan_after_guard(fleet: Fleet, robots: list[int]) -> None:
    """Robots the guard stopped are behind their plans: replan them (fresh); if some
    still cannot be planned, every moving robot is replanned together (in at most
    `GUARD_ORDERS` orders, and not again for a while after failures, `GUARD_BACKOFF`);
    failing that they wait and are retried next step (``stalled``)."""
    fleet.plan(robots, fresh=robots)
    if not fleet.stale.intersection(robots):
        return
    movers = [i for i, r in enumerate(fleet.robots) if r.purpose != IDLE]
    if fleet.t < fleet.guard_retry_at:
        fleet.skip_replan(movers)
        fleet.counters["guard_replans_skipped"] = fleet.counters.get("guard_replans_skipped", 0) + 1
        _stall(fleet, robots)
        return
    try:
        fleet.replan(movers, max_orders=GUARD_ORDERS)
        fleet.stale.difference_update(movers)
        fleet.guard_fails = 0
    except PlanningError:
        # nobody can be planned this step: they wait and try again next step
        fleet.guard_fails += 1
        fleet.guard_retry_at = fleet.t + min(2**fleet.guard_fails, GUARD_BACKOFF)
        _stall(fleet, robots)


def _stall(fleet: Fleet, robots: list[int]) -> None:
    """The stopped robots still unplanned wait this step and stay stale (retried next)."""
    for i in robots:
        if i in fleet.stale:
            fleet.stall(i)
    fleet.counters["stalled"] = fleet.counters.get("stalled", 0) + 1


def _retry_stale(fleet: Fleet) -> None:
    """Robots whose last replan failed try again (`Fleet.plan` treats them as fresh)."""
    fleet.plan(sorted(fleet.stale))
    if fleet.stale:
        fleet.counters["stalled"] = fleet.counters.get("stalled", 0) + 1


def simulate(
    fleet: Fleet,
    controller: Controller,
    max_steps: int,
    on_step: StepHook | None = None,
    claims: ClaimSource | None = None,
) -> str:
    """Run until done; returns ``"ok"`` or ``"timeout"``. `PlanningError` propagates.
    ``claims`` is asked after each step for a later claim (repeated claims); claims due
    after the run has ended are never made."""
    start = fleet.t
    while not (fleet.all_delivered() and controller.finished(fleet)):
        if fleet.t - start >= max_steps:
            return "timeout"
        step(fleet, controller)
        if claims is not None:
            new = claims(fleet)
            if new is not None:
                add_claim(fleet, controller, new)
        if on_step is not None:
            on_step(fleet)
    return "ok"
