"""Prioritized planning over a fleet (paper, Shared Space-Time Planner; SPEC.md / Planner).

Robots are planned one at a time against the reservations of the fixed
trajectories and of those planned before them. On a failure the same requests
are retried in another order: the failing robot first, then random orders from
the caller's seeded generator, a bounded number of times; then `PlanFailure`.

Prioritized planning is incomplete (a large fleet can fail in every order).
`plan_fleet_or_wait` is the fallback that never fails: the orders above first;
if all fail, one more pass in the first order in which every robot not yet
planned is reserved as waiting on its start for good. A robot is then planned
against that, or, if it has no trajectory, keeps its wait; so the result is
always collision-free (given fixed trajectories that keep off the start cells
from t0 on), and the robots left waiting are returned for the caller to retry
later (docs/semantics.md, Planner).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NoReturn

import numpy as np

from vah.errors import PlanningError
from vah.planning.astar import plan_path
from vah.planning.prefer import keep_prefix
from vah.planning.reservations import ReservationTable
from vah.planning.trajectory import Trajectory
from vah.world.grid import Grid


@dataclass(frozen=True, slots=True)
class Request:
    """One robot to plan: from (start, t0) through ``waypoints`` on F minus ``walls``."""

    robot: int
    start: int
    t0: int
    waypoints: tuple[int, ...]
    walls: frozenset[int] = frozenset()
    # a reference path from t0: ties go to the one that follows it longest
    prefer: tuple[int, ...] = ()
    slack: int = 0  # moves / steps the preferred trajectory may cost over the best (`keep_prefix`)
    # a lazy robot's trusted trajectory: its provisional detour is planned on the static map
    # (`keep_prefix` with ``ghost``) and this is reserved for the others instead, when free
    ghost: Trajectory | None = None


class PlanFailure(PlanningError):
    def __init__(self, message: str, robot: int) -> None:
        super().__init__(message)
        self.robot = robot


def plan_fleet(
    grid: Grid,
    requests: list[Request],
    fixed: dict[int, Trajectory] | None = None,
    rng: np.random.Generator | None = None,
    retries: int = 6,
    ghosted: set[int] | None = None,
    weight: float = 1.0,
    table: ReservationTable | None = None,
    stop_when_doomed: bool = False,
    max_orders: int | None = None,
) -> dict[int, Trajectory]:
    """Plan ``requests`` in the given order against ``fixed`` (reserved first).
    ``ghosted`` collects the robots whose ``ghost`` was reserved instead of their plan;
    ``weight`` is each search's weight (`plan_path`: 1 exact, > 1 bounded suboptimal).
    ``table``: the caller's table, already holding the fixed trajectories (``fixed``
    is then ignored); on success it also holds what was planned (each robot's plan,
    or its ghost for those in ``ghosted``), on failure it is left as it was given.

    ``stop_when_doomed``: a robot that fails when planned first, against the fixed
    trajectories alone, fails in every order (the others only add reservations, and
    the search is complete at any weight), so the orders left are not planned; their
    random orders are still drawn, and the run's RNG ends where it would. Only the
    failure's message differs (it names that robot, not the last order's first failure),
    so callers that show the message keep the default.

    ``max_orders``: plan at most this many orders; the rest fail unplanned, their random
    orders still drawn (the same RNG as when they are planned and fail)."""
    if max_orders is not None and max_orders < 1:
        raise ValueError(f"max_orders must be at least 1, got {max_orders}")
    own = table is None
    if table is None:
        base = ReservationTable(grid.size)
        for _, fixed_tr in sorted((fixed or {}).items()):
            base.reserve(fixed_tr)
    else:
        base = table
    order = list(range(len(requests)))
    tried: set[tuple[int, ...]] = set()
    last_fail: int | None = None
    doomed = False
    for attempt in range(retries + 1):
        key = tuple(order)
        if doomed or (max_orders is not None and attempt >= max_orders):
            tried.add(key)
        elif key not in tried:
            tried.add(key)
            # a pass on a copy of our own table; on the caller's, a failed pass is undone
            tb = base.copy() if own and attempt < retries else base
            out, ghosts, failed, held = _one_order(grid, requests, order, tb, weight)
            if failed is None:
                if ghosted is not None:
                    ghosted |= ghosts
                return out
            if not own:
                for tr in held:
                    base.release(tr)
            last_fail = failed
            doomed = stop_when_doomed and failed == order[0]
        if len(requests) <= 1:
            break
        if attempt == 0:
            # attempt 0 always runs (nothing tried yet) and did not return: a robot failed
            assert last_fail is not None
            order = [last_fail] + [k for k in order if k != last_fail]
        else:
            g = rng if rng is not None else np.random.default_rng(attempt)
            order = [int(k) for k in g.permutation(len(requests))]
    _fail(grid, requests, last_fail, len(tried))


def draw_failed_orders(rng: np.random.Generator, n: int, retries: int = 6) -> None:
    """Advance ``rng`` as `plan_fleet` does for ``n`` requests that fail in every
    order: one permutation per retry (none for a single request). A caller that
    skips a replan it expects to fail keeps the run's RNG where the replan leaves it."""
    if n > 1:
        for _ in range(retries):
            rng.permutation(n)


def _one_order(
    grid: Grid,
    requests: list[Request],
    order: list[int],
    table: ReservationTable,
    weight: float,
) -> tuple[dict[int, Trajectory], set[int], int | None, list[Trajectory]]:
    """One pass in ``order``, reserving into ``table``: (plans, ghosted robots, the
    request that failed or None, what was reserved, in order)."""
    out: dict[int, Trajectory] = {}
    ghosts: set[int] = set()
    held: list[Trajectory] = []
    for k in order:
        rq = requests[k]
        tr = plan_path(grid, rq.start, rq.t0, rq.waypoints, table, rq.walls, weight=weight)
        if tr is None:
            return out, ghosts, k, held
        if rq.prefer:
            tr = keep_prefix(
                grid,
                rq.prefer,
                rq.t0,
                rq.waypoints,
                table,
                rq.walls,
                tr,
                rq.slack,
                ghost=rq.ghost is not None,
                weight=weight,
            )
        if rq.ghost is not None and tr != rq.ghost and table.free_along(rq.ghost):
            table.reserve(rq.ghost)
            held.append(rq.ghost)
            ghosts.add(rq.robot)
        else:
            table.reserve(tr)
            held.append(tr)
        out[rq.robot] = tr
    return out, ghosts, None, held


def _fail(grid: Grid, requests: list[Request], last_fail: int | None, tried: int) -> NoReturn:
    rq = requests[last_fail if last_fail is not None else 0]
    raise PlanFailure(
        f"no trajectory for robot {rq.robot} from {grid.cell(rq.start)} at t={rq.t0} "
        f"through {[grid.cell(w) for w in rq.waypoints]} after {tried} planning order(s)",
        rq.robot,
    )


def plan_fleet_or_wait(
    grid: Grid,
    requests: list[Request],
    fixed: dict[int, Trajectory] | None = None,
    rng: np.random.Generator | None = None,
    retries: int = 6,
    weight: float = 1.0,
) -> tuple[dict[int, Trajectory], list[int]]:
    """`plan_fleet`, or when every order fails, plans in which the robots that found
    no trajectory wait in place; returns (trajectories, robots left waiting)."""
    try:
        return plan_fleet(grid, requests, fixed, rng, retries, weight=weight), []
    except PlanFailure:
        pass
    table = ReservationTable(grid.size)
    for _, fixed_tr in sorted((fixed or {}).items()):
        table.reserve(fixed_tr)
    waits = [Trajectory.wait(rq.t0, rq.start) for rq in requests]
    for w in waits:
        table.reserve(w)
    out: dict[int, Trajectory] = {}
    waiting: list[int] = []
    for k, rq in enumerate(requests):
        table.release(waits[k])
        tr = plan_path(grid, rq.start, rq.t0, rq.waypoints, table, rq.walls, weight=weight)
        if tr is None:
            tr = waits[k]
            waiting.append(rq.robot)
        table.reserve(tr)
        out[rq.robot] = tr
    return out, waiting
