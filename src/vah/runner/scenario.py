"""A scenario: layout, t = 0 allocation and the nominal mission, computed once per
(layout, N, rho) and cached, since every repetition and method shares them."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from vah.claims.allocation import AllocationRecord, exact_outcome, make_allocator, pinned_outcome
from vah.methods.base import Fleet, RobotState
from vah.methods.nominal import Nominal
from vah.planning import Trajectory
from vah.sensing import Visibility, visibility
from vah.sim import simulate
from vah.sim.record import Recorder
from vah.world import Allocation, Layout, load_layout


@dataclass(frozen=True)
class Scenario:
    layout: Layout
    alloc: Allocation
    vis: Visibility
    nominal: tuple[Trajectory, ...]  # planned at t = 0
    steps: tuple[dict, ...]  # the executed nominal mission, t = 0 .. T_nom
    T_nom: int
    # how ``alloc`` was obtained (the trace's ``allocation``)
    allocation: AllocationRecord | None = None
    weight: float = 1.0  # the planner's search weight (RunConfig.plan_weight): 1 exact, > 1 bounded

    @property
    def n(self) -> int:
        return len(self.alloc)


_CACHE: dict[tuple, Scenario] = {}
_ASK = threading.Lock()  # one model call per allocation even when threads share the cache
_LAYOUTS: dict[tuple, Layout] = {}


def get_layout(path: str | None, robots: int, station_seed: int = 0) -> Layout:
    key = (path, robots if path and path.endswith(".map") else 0, station_seed)
    lay = _LAYOUTS.get(key)
    if lay is None:
        lay = load_layout(path, robots=robots, seed=station_seed)
        _LAYOUTS[key] = lay
    return lay


def new_fleet(sc: Scenario, t: int = 0, rng: np.random.Generator | None = None) -> Fleet:
    """The fleet at time t of the nominal mission, its trusted plans the nominal rest."""
    g = sc.layout.grid
    st = sc.steps[t]
    pos = [g.id(tuple(p)) for p in st["positions"]]
    plans = (
        [tr.suffix(t) for tr in sc.nominal] if sc.nominal else [Trajectory.wait(t, p) for p in pos]
    )
    jobs = sc.alloc.jobs
    return Fleet(
        grid=g,
        vis=sc.vis,
        jobs=jobs,
        t=t,
        robots=[
            RobotState.start(*a)
            for a in zip(jobs, pos, st["carrying"], st["delivered"], plans, strict=True)
        ],
        rng=rng if rng is not None else np.random.default_rng(0),
        plan_weight=sc.weight,
    )


def allocation_key(
    allocator: str = "exact", llm=None, pinned: AllocationRecord | None = None
) -> tuple:
    """What decides the allocation of a (layout, N): the pinned choice, else the allocator (and its
    endpoint)."""
    if pinned is not None:
        return ("pinned", pinned)
    return (allocator,) if allocator == "exact" else (allocator, llm)


def get_scenario(
    layout: Layout,
    robots: int,
    rho: int = 2,
    allocator: str = "exact",
    llm=None,
    pinned: AllocationRecord | None = None,
    weight: float = 1.0,
) -> Scenario:
    """The scenario of (layout, N, rho) under ``allocator`` (or the ``pinned`` allocation),
    planned with search weight ``weight`` (1 = exact), cached."""
    akey = allocation_key(allocator, llm, pinned)
    key = (layout.source, layout.generated, robots, rho, akey, weight)
    sc = _CACHE.get(key)
    if sc is not None:
        return sc
    if pinned is not None:
        outcome = pinned_outcome(layout, robots, pinned)
    elif allocator == "exact":
        outcome = exact_outcome(layout, robots)
    else:
        with _ASK:
            sc = _CACHE.get(key)
            if sc is not None:
                return sc
            outcome = make_allocator(allocator, llm).allocate(layout, robots)
    alloc = outcome.alloc
    vis = visibility(layout.grid, rho)
    g = layout.grid
    fleet = Fleet(
        grid=g,
        vis=vis,
        jobs=alloc.jobs,
        t=0,
        robots=[
            RobotState.start(j, s, False, False, Trajectory.wait(0, s))
            for j, s in zip(alloc.jobs, alloc.starts, strict=True)
        ],
        rng=np.random.default_rng(0),
        plan_weight=weight,
    )
    ctl = Nominal()
    ctl.begin(fleet)
    nominal = tuple(r.plan for r in fleet.robots)
    rec = Recorder(fleet)
    fleet.step.changed = set(range(robots))
    rec.record(fleet, all_plans=True)
    simulate(fleet, ctl, max_steps=100 * g.size, on_step=rec.record)
    sc = Scenario(layout, alloc, vis, nominal, tuple(rec.steps), fleet.t, outcome.record, weight)
    _CACHE[key] = sc
    return sc
