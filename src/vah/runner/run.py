"""One run, end to end: scenario -> t_H -> claim -> operator -> method -> trace -> metrics.

Every method of a repetition starts from the same fleet state at t_H, the same
claim X and the same seed (paper, Baselines; SPEC.md / Operator and claims).
Random streams are split from the run's seed by purpose, so a run can be
re-run alone anywhere and gives the same result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

import vah
from vah.claims import OPERATORS, ClaimState, clusters, compose_message, draw_claim
from vah.claims.clusters import Cluster
from vah.claims.real import draw_real
from vah.errors import ClaimError, ConfigError, OperatorError, PlanningError, VahError
from vah.methods import METHODS
from vah.methods.base import Fleet
from vah.metrics import excess, run_metrics
from vah.runner.config import RunConfig
from vah.runner.scenario import Scenario, get_layout, get_scenario, new_fleet
from vah.sim import ClaimSource, NewClaim, avoid_real, scan, simulate
from vah.sim.record import Recorder
from vah.verification import VERIFIERS

# purposes of the random streams split from a run's seed (the later claims of repeated
# claims have their own, one per claim: the first claim's streams never move)
_T_H, _CLAIM, _METHOD, _MESSAGE, _REAL = 1, 2, 3, 4, 5
_LATER_CLAIM, _LATER_MESSAGE, _LATER_REAL = 6, 7, 8
#: Draws a later claim may take before it is skipped (a state late in a run often admits
#: none: the earlier claims are walls too, and 500 failing draws would dominate the run).
LATER_BUDGET = 100


def rng_for(seed: int, purpose: int, k: int | None = None) -> np.random.Generator:
    key = (purpose,) if k is None else (purpose, k)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


@dataclass
class Injection:
    """The shared start of every method of one repetition."""

    t_H: int | None
    claim: frozenset[int]
    clusters: list[Cluster]
    redraws: dict[str, int]
    draws: int
    detail: dict
    operator: dict
    # the claimed cells that are real obstacles (true_fraction > 0)
    real: frozenset[int] = frozenset()


@dataclass
class RunResult:
    config: RunConfig
    trace: dict
    metrics: dict
    status: str
    error: str | None = None
    wall: float = 0.0
    counters: dict = field(default_factory=dict)


def draw_t_h(sc: Scenario, seed: int) -> int:
    hi = sc.T_nom // 5
    if hi < 1:
        raise ConfigError(
            f"nominal makespan T_nom={sc.T_nom} is too short to inject a claim (needs >= 5)"
        )
    return int(rng_for(seed, _T_H).integers(1, hi + 1))


def claim_state(sc: Scenario, t_h: int) -> ClaimState:
    f = new_fleet(sc, t_h)
    lay = sc.layout
    g = lay.grid
    return ClaimState(
        grid=g,
        rho=sc.vis.rho,
        t_H=t_h,
        pos=tuple(r.pos for r in f.robots),
        carrying=tuple(r.carrying for r in f.robots),
        delivered=tuple(r.delivered for r in f.robots),
        jobs=sc.alloc.jobs,
        trusted=tuple(r.plan for r in f.robots),
        pickups=frozenset(g.id(c) for c in lay.pickups),
        dropoffs=frozenset(g.id(c) for c in lay.dropoffs),
    )


def inject(sc: Scenario, cfg: RunConfig) -> Injection:
    """t_H, the claim X (redraws counted), the message and the operator's reading."""
    if cfg.category == "none":
        return Injection(None, frozenset(), [], {}, 0, {}, {})
    t_h = draw_t_h(sc, cfg.seed)
    st = claim_state(sc, t_h)
    d = draw_claim(cfg.category, st, rng_for(cfg.seed, _CLAIM))
    g = sc.layout.grid
    template, message = compose_message(g, d.cells, rng_for(cfg.seed, _MESSAGE))
    op = OPERATORS.make(cfg.operator, **({"cfg": cfg.llm} if cfg.operator == "llm" else {}))
    res = op.receive(g, message)
    xy = lambda c: [c % g.width, c // g.width]  # noqa: E731
    operator = {
        "name": cfg.operator,
        "template": template,
        "message": message,
        "accepted": res.accepted,
        "dropped": [list(d) for d in res.dropped],
        "reason": res.reason,
        **({"log": res.log} if res.log else {}),
    }
    if not res.accepted:
        raise OperatorError(f"operator {cfg.operator!r} refused the claim: {res.reason}")
    claim = res.cells  # what the operator accepted, never written to G_true
    cl = clusters(g, claim, st.trajectory_cells())
    operator["accepted_cells"] = [xy(c) for c in sorted(claim)]
    redraws, real = d.redraws, frozenset[int]()
    if cfg.true_fraction > 0:  # its own stream: p = 0 draws nothing and changes nothing
        rd = draw_real(claim, st, cfg.true_fraction, rng_for(cfg.seed, _REAL))
        real = rd.cells
        if rd.redraws:
            redraws = {**redraws, **rd.redraws}
    return Injection(t_h, claim, cl, redraws, d.draws, d.detail, operator, real)


def _cluster_json(g, q: Cluster) -> dict:
    return {
        "id": q.id,
        "cells": [[c % g.width, c // g.width] for c in sorted(q.cells)],
        "impact": q.impact,
    }


def _injection_json(g, t: int, cells, real, cl, redraws: dict, detail: dict) -> dict:
    """One entry of the trace's ``injections`` (docs/trace-format.md)."""
    xy = lambda c: [c % g.width, c // g.width]  # noqa: E731
    return {
        "t": t,
        "cells": [xy(c) for c in sorted(cells)],
        "real": [xy(c) for c in sorted(real)],
        "clusters": [_cluster_json(g, q) for q in cl],
        "redraws": dict(redraws),
        "claim_detail": dict(detail),
    }


def later_claims(
    sc: Scenario, cfg: RunConfig, inj: Injection, log: list[dict]
) -> ClaimSource | None:
    """The claim source of repeated claims: claim k = 1 .. K - 1 at
    t_H + k T, drawn by the category's generator on the run's state at that step (its
    positions, jobs and current trajectories as the trusted ones; the cells already
    claimed are neither claimable nor passable, so Naive stays feasible), read by the
    operator, its real cells drawn as at t_H. Every stream is split from the run's seed
    by (purpose, k). A claim that cannot be drawn or is refused is skipped and logged
    (``skipped_injections``). Appends each claim made to ``log`` (the trace's
    ``injections``). None when K = 1."""
    if cfg.claims <= 1 or inj.t_H is None:
        return None
    due = {inj.t_H + k * cfg.claim_every: k for k in range(1, cfg.claims)}
    lay = sc.layout
    g = lay.grid
    pickups = frozenset(g.id(c) for c in lay.pickups)
    dropoffs = frozenset(g.id(c) for c in lay.dropoffs)
    op = OPERATORS.make(cfg.operator, **({"cfg": cfg.llm} if cfg.operator == "llm" else {}))

    def source(fleet: Fleet) -> NewClaim | None:
        k = due.get(fleet.t)
        if k is None:
            return None
        t = fleet.t
        st = ClaimState(
            grid=g,
            rho=sc.vis.rho,
            t_H=t,
            pos=tuple(r.pos for r in fleet.robots),
            carrying=tuple(r.carrying for r in fleet.robots),
            delivered=tuple(r.delivered for r in fleet.robots),
            jobs=sc.alloc.jobs,
            trusted=tuple(r.plan.suffix(t) for r in fleet.robots),
            pickups=pickups,
            dropoffs=dropoffs,
            taken=frozenset(fleet.X),
        )
        try:
            d = draw_claim(
                cfg.category, st, rng_for(cfg.seed, _LATER_CLAIM, k), budget=LATER_BUDGET
            )
            _, message = compose_message(g, d.cells, rng_for(cfg.seed, _LATER_MESSAGE, k))
            res = op.receive(g, message)
            if not res.accepted:
                raise OperatorError(f"operator {cfg.operator!r} refused the claim: {res.reason}")
            cells = frozenset(res.cells) - fleet.X
            if not cells:
                raise ClaimError("the operator accepted no new cell")
            redraws, real = dict(d.redraws), frozenset[int]()
            if cfg.true_fraction > 0:
                rd = draw_real(
                    cells,
                    replace(st, taken=fleet.real),
                    cfg.true_fraction,
                    rng_for(cfg.seed, _LATER_REAL, k),
                )
                real = rd.cells
                redraws.update(rd.redraws)
        except (ClaimError, OperatorError) as err:
            fleet.extra.setdefault("skipped_injections", []).append({"t": t, "why": str(err)})
            fleet.counters["claims_skipped"] = fleet.counters.get("claims_skipped", 0) + 1
            return None
        first = max((q.id for q in fleet.extra.get("clusters", [])), default=-1) + 1
        cl = tuple(clusters(g, cells, st.trajectory_cells(), first))
        log.append(_injection_json(g, t, cells, real, cl, redraws, d.detail))
        fleet.counters["claims_injected"] += 1
        return NewClaim(cells, real, cl)

    return source


def _trace_head(sc: Scenario, cfg: RunConfig, inj: Injection) -> dict:
    lay, g = sc.layout, sc.layout.grid
    xy = lambda c: [c % g.width, c // g.width]  # noqa: E731
    return {
        "format": "vah-trace",
        "version": 1,
        "vah_version": vah.__version__,
        "layout": lay.name,
        "width": g.width,
        "height": g.height,
        "blocked": [list(c) for c in g.blocked_cells()],
        "pickups": [list(c) for c in lay.pickups],
        "dropoffs": [list(c) for c in lay.dropoffs],
        "robots": [
            {
                "id": i,
                "start": xy(sc.alloc.starts[i]),
                "pickup": xy(j.pickup),
                "dropoff": xy(j.dropoff),
                "station": j.station,
            }
            for i, j in enumerate(sc.alloc.jobs)
        ],
        "rho": sc.vis.rho,
        "planner": {"name": "exact" if sc.weight == 1.0 else "bounded", "weight": sc.weight},
        "replans": "local" if cfg.local_replans() else "all",
        "method": cfg.method,
        "category": cfg.category,
        "seed": cfg.seed,
        "t_H": inj.t_H,
        "T_nom": sc.T_nom,
        "claim": [xy(c) for c in sorted(inj.claim)],
        "true_fraction": cfg.true_fraction,
        "real": [xy(c) for c in sorted(inj.real)],
        "clusters": [
            {"id": q.id, "cells": [xy(c) for c in sorted(q.cells)], "impact": q.impact}
            for q in inj.clusters
        ],
        "redraws": inj.redraws,
        "claim_detail": {k: v for k, v in inj.detail.items()},
        "claims": cfg.claims,
        "claim_every": cfg.claim_every,
        "injections": []
        if inj.t_H is None
        else [
            _injection_json(g, inj.t_H, inj.claim, inj.real, inj.clusters, inj.redraws, inj.detail)
        ],
        "operator": inj.operator,
        **({"allocation": sc.allocation.trace_section()} if sc.allocation is not None else {}),
    }


def _allocation_metrics(sc: Scenario, m: dict) -> None:
    """A non-exact allocator's cost, the exact cost and the gap (exact runs keep their metrics
    unchanged)."""
    if sc.allocation is not None and sc.allocation.allocator != "exact":
        m.update(sc.allocation.metrics())


def run_method(sc: Scenario, cfg: RunConfig, inj: Injection, **method_kw) -> RunResult:
    """Run ``cfg.method`` from the shared state at t_H (or t = 0 without a claim)."""
    t0 = time.perf_counter()
    spec = METHODS.spec(cfg.method)
    if inj.t_H is None and cfg.method != "nominal":
        raise ConfigError(
            f"method {cfg.method!r} needs a claim: pass --category low|high|mixed|kill"
        )
    trace = _trace_head(sc, cfg, inj)
    if inj.t_H is None:
        trace["steps"] = [dict(s) for s in sc.steps]
        trace["status"] = "ok"
        trace["counters"] = {}
        m = run_metrics(trace)
        _allocation_metrics(sc, m)
        trace["metrics"] = m
        return RunResult(cfg, trace, m, "ok", wall=time.perf_counter() - t0)
    fleet = new_fleet(sc, inj.t_H, rng_for(cfg.seed, _METHOD))
    fleet.t_H = inj.t_H
    fleet.X = inj.claim
    fleet.Xt = set(inj.claim)
    fleet.trusted = [r.plan for r in fleet.robots]
    fleet.extra["clusters"] = inj.clusters
    fleet.real = inj.real
    fleet.full_inputs = cfg.full_inputs()
    fleet.local_replans = cfg.local_replans()
    if cfg.claims > 1:  # repeated claims: counted (K = 1 keeps the paper's counters as they were)
        fleet.counters["claims_injected"] = 1
    takes_v = cfg.method in ("vah", "vah-plus")  # only VAH and vah-plus take a verification module
    kw = dict(method_kw) if takes_v else {}
    if takes_v and "verifier" not in kw:
        if cfg.verifier == "llm":  # vah-plus puts it under its own prompt and rules
            kw["verifier"] = VERIFIERS.make("llm", cfg=cfg.llm)
        else:
            kw["verifier_name"] = cfg.verifier
    ctl = spec.factory(**kw)
    rec = Recorder(fleet, plans=cfg.record_plans)
    prefix = [dict(s) for s in sc.steps[: inj.t_H]]
    status, error = "ok", None
    fleet.log("claim", cells=len(inj.claim), clusters=len(inj.clusters))
    scan(fleet)  # the scan at t_H, before any decision
    try:
        ctl.begin(fleet)
        avoid_real(fleet)  # real cells seen by the scan at t_H are walls for every method
        fleet.step.changed = set(range(fleet.n))
        rec.record(fleet, all_plans=True)
        status = simulate(
            fleet,
            ctl,
            cfg.max_steps,
            on_step=rec.record,
            claims=later_claims(sc, cfg, inj, trace["injections"]),
        )
        if status == "timeout":
            error = f"did not finish within {cfg.max_steps} steps after t_H"
    except PlanningError as err:
        status, error = ("infeasible" if fleet.t == inj.t_H else "failed"), str(err)
        if not rec.steps:
            rec.record(fleet, all_plans=False)
    trace["steps"] = prefix + rec.steps
    trace["status"] = status
    trace["error"] = error
    trace["counters"] = dict(fleet.counters)
    trace.update({k: v for k, v in fleet.extra.items() if k != "clusters"})
    stats = getattr(getattr(ctl, "V", None), "stats", None)
    if isinstance(stats, dict):  # an LLM module's counters (calls, attempts, tokens, ...)
        trace["llm"] = dict(stats)
    m = run_metrics(trace)
    if status != "ok":  # an unfinished run has no costs, not partial ones
        m = {k: None for k in m}
    # llm_calls, llm_attempts, llm_invalid_answers, llm_fallbacks, tokens, latency
    if "llm" in trace:
        m.update({k: v for k, v in trace["llm"].items() if isinstance(v, int | float)})
    _allocation_metrics(sc, m)
    trace["metrics"] = m
    return RunResult(cfg, trace, m, status, error, time.perf_counter() - t0, dict(fleet.counters))


def nominal_moves(sc: Scenario, t_h: int | None) -> list[int]:
    """c(pi_i^nom): each robot's moves on its nominal plan from t_H on."""
    t = t_h or 0
    return [tr.suffix(t).moves() for tr in sc.nominal]


def scenario_for(cfg: RunConfig) -> Scenario:
    """The shared scenario of ``cfg``: its layout, N, rho and t = 0 allocation
    (``cfg.allocator``)."""
    lay = get_layout(cfg.layout, cfg.robots, cfg.station_seed)
    return get_scenario(
        lay, cfg.robots, cfg.rho, cfg.allocator, cfg.llm, cfg.allocation, cfg.plan_weight()
    )


def run(cfg: RunConfig, **method_kw) -> RunResult:
    """Run one configuration; metrics include ``excess`` D_m against the reference
    (Nominal; Oracle when ``cfg.true_fraction > 0``)."""
    sc = scenario_for(cfg)
    inj = inject(sc, cfg)
    res = run_method(sc, cfg, inj, **method_kw)
    add_excess(res, sc, inj, _oracle_moves(sc, cfg, inj, [res]))
    return res


def _oracle_moves(
    sc: Scenario, cfg: RunConfig, inj: Injection, done: list[RunResult]
) -> list[int] | None:
    """Oracle's moves, the excess reference when claims may be true (None at p = 0 or
    without a claim: the reference is Nominal, as in the paper)."""
    if cfg.true_fraction <= 0 or inj.t_H is None:
        return None
    ora = next((r for r in done if r.config.method == "oracle"), None)
    if ora is None:
        ora = run_method(sc, cfg.model_copy(update={"method": "oracle"}), inj)
    return ora.metrics.get("moves") if ora.status == "ok" else []


def add_excess(
    res: RunResult, sc: Scenario, inj: Injection, oracle_moves: list[int] | None = None
) -> None:
    """D_m against Nominal; with ``oracle_moves`` (claims may be true) against Oracle,
    Nominal's kept as ``excess_nominal``. An unfinished Oracle (``[]``) leaves D_m None."""
    nm = nominal_moves(sc, inj.t_H)
    moves = res.metrics.get("moves")
    if oracle_moves is None:
        res.metrics["excess"] = excess(moves, nm) if moves is not None else None
    else:
        # [] = Oracle unfinished
        res.metrics["excess"] = (
            excess(moves, oracle_moves) if moves is not None and oracle_moves else None
        )
        res.metrics["excess_nominal"] = excess(moves, nm) if moves is not None else None
        res.trace["reference"] = "oracle"
        res.trace["oracle_moves"] = list(oracle_moves) or None
    res.trace["metrics"] = res.metrics
    res.trace["nominal_moves"] = nm


def run_methods(
    cfg: RunConfig, methods: list[str], **method_kw
) -> tuple[Injection, list[RunResult]]:
    """Every method on one shared injection (the paper's comparison on one claim)."""
    sc = scenario_for(cfg)
    inj = inject(sc, cfg)
    out = []
    for m in methods:
        c = cfg.model_copy(update={"method": m})
        out.append(run_method(sc, c, inj, **method_kw))
    ref = _oracle_moves(sc, cfg, inj, out)
    for res in out:
        add_excess(res, sc, inj, ref)
    return inj, out


__all__ = [
    "Injection",
    "RunConfig",
    "RunResult",
    "VahError",
    "inject",
    "run",
    "run_method",
    "run_methods",
    "scenario_for",
]
