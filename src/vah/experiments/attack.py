"""A worst-case attacker: the claim of at most k cells that costs a
method most, found with a fixed simulation budget.

The attacker sees what the category generators see at t_H (docs/semantics.md, "Worst-case
attacker"): the fleet state and the trusted trajectories. Its claims are sets of at most
k cells, each on a remaining trusted trajectory or 4-adjacent to one (the cells Low, High
and Mixed may claim on or near a path), admissible as theirs (free, not a robot's cell,
not a pickup or drop-off, and every remaining job still reachable in F \\ X: Naive Replan
stays feasible). t_H is the run's (drawn from the seed as in every run); the claim is
handed to the method as the compromised operator's accepted cells (p = 0: every claimed
cell is false). The objective is the method's D_m over Nominal; a run that does not
finish (timeout, planning failure) ranks above every finished one.

Search (deterministic for a seed, whatever the number of workers): a third of the budget
on random claims of exactly k cells, the rest on local search from the best claims found
(move one cell to a candidate within Chebyshev distance 3, or anywhere; add or drop a
cell), hill-climbing from each start until a few batches bring nothing better, then the
next start. Claims are evaluated in batches of `BATCH`, in parallel over a process pool
(`vah.experiments.executors.map_ordered`), results taken in submission order. When every
claim of at most k cells fits in the budget they are all evaluated (exhaustive).
A claim already evaluated is not evaluated again and costs nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from vah.claims import ClaimState, clusters, feasible_jobs
from vah.claims.generators import _eligible
from vah.errors import ConfigError
from vah.experiments.executors import map_ordered
from vah.runner import RunConfig
from vah.runner.run import Injection, add_excess, claim_state, draw_t_h, run_method, scenario_for
from vah.world import INF

#: Claims evaluated per batch (fixed, so the search does not depend on the worker count).
BATCH = 8
#: Batches without a better claim before local search moves to its next start.
PATIENCE = 3
_ATTACK_STREAM = 9  # the attacker's random stream, split from the seed like the runner's


class AttackConfig(BaseModel):
    """One search (`vah attack`). Frozen; change with ``model_copy``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    method: str = Field("vah", description="The method attacked (a registered name).")
    robots: int = Field(12, ge=1, le=1000, description="Fleet size N.")
    seed: int = Field(0, ge=0, description="The run's seed (t_H) and the search's random stream.")
    cells: int = Field(3, ge=1, le=50, description="k: the claim has at most k cells.")
    budget: int = Field(
        100, ge=1, le=100_000, description="Simulations the search may run (the method's runs)."
    )
    layout: str | None = Field(
        None, description="A .map or side-file .toml; None is the embedded warehouse."
    )
    rho: int = Field(2, ge=0, le=10, description="Chebyshev sensing radius rho.")
    verifier: str = Field("deterministic", description="Verification module used by VAH.")
    max_steps: int = Field(
        3000, ge=1, description="Steps after t_H before a run is declared timed out."
    )
    workers: int = Field(
        1, ge=1, le=256, description="Processes evaluating claims (execution only: same result)."
    )

    def run_config(self) -> RunConfig:
        return RunConfig(
            robots=self.robots,
            seed=self.seed,
            method=self.method,
            category="low",
            layout=self.layout,
            rho=self.rho,
            verifier=self.verifier,
            max_steps=self.max_steps,
            record_plans=False,
        )


@dataclass(frozen=True)
class Score:
    """One evaluated claim: D_m over Nominal (None when the run did not finish) and the status."""

    cells: tuple[int, ...]
    excess: int | None
    status: str

    @property
    def key(self) -> tuple[int, int]:
        """Larger is worse for the defender: an unfinished run first, then D_m."""
        return (0, self.excess or 0) if self.status == "ok" else (1, 0)


@dataclass
class AttackResult:
    config: AttackConfig
    t_H: int
    candidates: int
    best: Score
    evaluated: int
    top: list[Score] = field(default_factory=list)  # the worst claims found, worst first
    exhaustive: bool = False
    # best D_m after each evaluation (search progress)
    history: list[int] = field(default_factory=list)


def candidate_cells(st: ClaimState) -> list[int]:
    """Cells a claim may use: eligible (as for Low / High / Mixed) and on a remaining trusted
    trajectory or 4-adjacent to one."""
    ok = _eligible(st)
    on = st.trajectory_cells()
    g = st.grid
    near = set(on)
    for c in on:
        near.update(g.neighbours[c])
    return sorted(c for c in near if ok(c))


class DetourProxy:
    """The moves a claim S adds to the trusted routes it meets, with S as walls (each
    affected robot's shortest route through its remaining waypoints): what Naive Replan
    would pay, computed without a simulation. A claim that seals a route scores 0 (it is
    inadmissible anyway). Cheap enough to rank thousands of claims."""

    def __init__(self, st: ClaimState) -> None:
        self.g = st.grid
        self.legs: list[list[int]] = []
        self.through: dict[int, list[int]] = {}
        for i in range(st.n):
            if st.delivered[i]:
                self.legs.append([])
                continue
            j = st.jobs[i]
            self.legs.append(
                [st.pos[i], *([j.dropoff] if st.carrying[i] else [j.pickup, j.dropoff])]
            )
            for c in set(st.remaining(i)):
                self.through.setdefault(c, []).append(i)
        self.base = [
            sum(self.g.distance(a, b) for a, b in zip(r, r[1:], strict=False)) for r in self.legs
        ]
        self._memo: dict[frozenset[int], int] = {}

    def __call__(self, cells) -> int:
        w = frozenset(cells)
        hit = self._memo.get(w)
        if hit is not None:
            return hit
        robots = sorted({i for c in w for i in self.through.get(c, [])})
        extra = 0
        for i in robots:
            r = self.legs[i]
            new = sum(self.g.distance(a, b, w) for a, b in zip(r, r[1:], strict=False))
            if new >= INF:
                extra = 0
                break
            extra += max(0, new - self.base[i])
        self._memo[w] = extra
        return extra


def _injection(sc, st: ClaimState, t_h: int, cells: tuple[int, ...]) -> Injection:
    g = sc.layout.grid
    claim = frozenset(cells)
    xy = [[c % g.width, c // g.width] for c in sorted(claim)]
    op = {
        "name": "attack",
        "template": None,
        "message": None,
        "accepted": True,
        "accepted_cells": xy,
        "dropped": [],
        "reason": "the attacker's claim",
    }
    return Injection(
        t_h, claim, clusters(g, claim, st.trajectory_cells()), {}, 1, {"attack": True}, op
    )


def evaluate(args: tuple[RunConfig, int, tuple[int, ...]]) -> Score:
    """Run the method on one claim (a pure function of its arguments: any process)."""
    cfg, t_h, cells = args
    sc = scenario_for(cfg)
    st = claim_state(sc, t_h)
    inj = _injection(sc, st, t_h, cells)
    res = run_method(sc, cfg, inj)
    add_excess(res, sc, inj)
    return Score(cells, res.metrics.get("excess"), res.status)


def replay_traces(cfg: AttackConfig, t_h: int, cells: tuple[int, ...]) -> list[dict]:
    """The attacked method's and Nominal's traces on one claim, with plans (for the replay)."""
    rc = cfg.run_config().model_copy(update={"record_plans": True})
    sc = scenario_for(rc)
    st = claim_state(sc, t_h)
    inj = _injection(sc, st, t_h, cells)
    out = []
    for m in dict.fromkeys([cfg.method, "nominal"]):
        res = run_method(sc, rc.model_copy(update={"method": m}), inj)
        add_excess(res, sc, inj)
        out.append(res.trace)
    return out


class _Search:
    def __init__(self, cfg: AttackConfig) -> None:
        self.cfg = cfg
        self.rc = cfg.run_config()
        sc = scenario_for(self.rc)
        self.t_h = draw_t_h(sc, cfg.seed)
        self.st = claim_state(sc, self.t_h)
        self.pool = candidate_cells(self.st)
        if not self.pool:
            raise ConfigError(
                f"attack: no claimable cell on or near a trusted path at t_H={self.t_h}"
            )
        self.grid = self.st.grid
        self.detour = DetourProxy(self.st)
        self.proxy = {c: self.detour((c,)) for c in self.pool}
        w = np.array([(1.0 + self.proxy[c]) ** 2 for c in self.pool])
        self.bias = w / w.sum()
        self.rng = np.random.default_rng(
            np.random.SeedSequence(cfg.seed, spawn_key=(_ATTACK_STREAM,))
        )
        self.seen: dict[tuple[int, ...], Score] = {}
        self.left = cfg.budget
        self.history: list[int] = []
        self._admissible: dict[tuple[int, ...], bool] = {}

    def admissible(self, cells: tuple[int, ...]) -> bool:
        ok = self._admissible.get(cells)
        if ok is None:
            ok = not feasible_jobs(self.st, set(cells))
            self._admissible[cells] = ok
        return ok

    def best(self) -> Score:
        return max(self.seen.values(), key=lambda s: (s.key, [-c for c in s.cells]))

    def run(self, claims: list[tuple[int, ...]]) -> list[Score]:
        """Evaluate new admissible claims (at most the budget left), in batches, in order."""
        todo = list(dict.fromkeys(c for c in claims if c not in self.seen and self.admissible(c)))[
            : self.left
        ]
        if not todo:
            return []
        out = map_ordered(evaluate, [(self.rc, self.t_h, c) for c in todo], self.cfg.workers)
        for s in out:
            self.seen[s.cells] = s
            self.left -= 1
            b = self.best()
            self.history.append(b.excess if b.status == "ok" and b.excess is not None else -1)
        return out

    def random_claim(self, k: int, biased: bool = False) -> tuple[int, ...] | None:
        k = min(k, len(self.pool))
        for _ in range(100):
            idx = self.rng.choice(
                len(self.pool), size=k, replace=False, p=self.bias if biased else None
            )
            c = tuple(sorted(self.pool[i] for i in idx))
            if self.admissible(c):
                return c
        return None

    def near(self, cells, r: int = 3) -> list[int]:
        w = self.grid.width
        return [
            c
            for c in self.pool
            if c not in cells
            and any(max(abs(c % w - x % w), abs(c // w - x // w)) <= r for x in cells)
        ]

    def greedy_claims(self, count: int) -> list[tuple[int, ...]]:
        """From each of the ``count`` cells of longest detour, grow a claim one cell at a
        time by the nearby cell that adds most to the detour of the whole claim (cells
        that block together: a corner, both ends of a passage). No simulation."""
        k = self.cfg.cells
        seeds = sorted(self.pool, key=lambda c: (-self.proxy[c], c))[:count]
        out: list[tuple[int, ...]] = []
        for c0 in seeds:
            cl = [c0]
            while len(cl) < k:
                opts = [c for c in self.near(cl) if self.admissible(tuple(sorted([*cl, c])))]
                if not opts:
                    break
                cl.append(max(opts, key=lambda c: (self.detour([*cl, c]), -c)))
            out.append(tuple(sorted(cl)))
        return out

    def neighbour(self, cur: tuple[int, ...]) -> tuple[int, ...]:
        k, pool, g = self.cfg.cells, self.pool, self.grid
        s = set(cur)
        u = float(self.rng.random())
        if u < 0.1 and len(s) < k:
            s.add(pool[int(self.rng.integers(len(pool)))])
        elif u < 0.2 and len(s) > 1:
            s.discard(sorted(s)[int(self.rng.integers(len(s)))])
        else:
            old = sorted(s)[int(self.rng.integers(len(s)))]
            if u < 0.8:  # a nearby cell: the same corridor, a step aside
                ox, oy = old % g.width, old // g.width
                near = [
                    c
                    for c in pool
                    if c not in s and max(abs(c % g.width - ox), abs(c // g.width - oy)) <= 3
                ]
            else:  # anywhere, cells that lengthen trusted routes most preferred
                near = [pool[int(self.rng.choice(len(pool), p=self.bias))]]
                near = [c for c in near if c not in s]
            if near:
                s.discard(old)
                s.add(near[int(self.rng.integers(len(near)))])
        return tuple(sorted(s))

    def search(self) -> AttackResult:
        k, pool = self.cfg.cells, self.pool
        total = sum(math.comb(len(pool), j) for j in range(1, min(k, len(pool)) + 1))
        if total <= self.cfg.budget:  # every claim fits in the budget: evaluate them all
            every = [c for j in range(1, min(k, len(pool)) + 1) for c in combinations(pool, j)]
            for i in range(0, len(every), BATCH):
                self.run(every[i : i + BATCH])
            return self._result(exhaustive=True)
        restarts = max(1, self.cfg.budget // 3)
        self.run(self.greedy_claims(max(1, self.cfg.budget // 6)))
        tries = 0
        while len(self.seen) < restarts and self.left > 0 and tries < 20 * restarts:
            # half the random claims uniform over the candidates, half biased to long detours
            batch = [
                c
                for c in (self.random_claim(k, biased=bool(j % 2)) for j in range(BATCH))
                if c is not None
            ]
            tries += BATCH
            self.run(batch[: restarts - len(self.seen)])
        starts = sorted(self.seen.values(), key=lambda s: s.key, reverse=True)
        for start in starts:
            if self.left <= 0:
                break
            cur, idle = start, 0
            while self.left > 0 and idle < PATIENCE:
                cand = [self.neighbour(cur.cells) for _ in range(BATCH)]
                got = self.run(cand)
                better = max(got, key=lambda s: s.key, default=None)
                if better is not None and better.key > cur.key:
                    cur, idle = better, 0
                else:
                    idle += 1
                if not got:  # nothing new around here
                    idle = PATIENCE
        return self._result(exhaustive=False)

    def _result(self, exhaustive: bool) -> AttackResult:
        if not self.seen:
            raise ConfigError(
                f"attack: no admissible claim of at most {self.cfg.cells} cells found at "
                f"t_H={self.t_h}"
            )
        top = sorted(
            self.seen.values(), key=lambda s: (s.key, [-c for c in s.cells]), reverse=True
        )[:5]
        return AttackResult(
            self.cfg,
            self.t_h,
            len(self.pool),
            top[0],
            len(self.seen),
            top,
            exhaustive,
            self.history,
        )


def attack(cfg: AttackConfig) -> AttackResult:
    """Search the claim of at most ``cfg.cells`` cells that maximises ``cfg.method``'s D_m."""
    from vah.methods import METHODS

    METHODS.spec(cfg.method)
    if cfg.method == "nominal":
        raise ConfigError(
            "attack: nominal ignores every claim (its D_m is 0); attack another method"
        )
    return _Search(cfg).search()


def random_claims(cfg: AttackConfig, count: int, seed: int) -> list[Score]:
    """``count`` random admissible claims of exactly ``cfg.cells`` cells (the baseline the
    search must beat), drawn from their own stream ``seed``, each evaluated."""
    s = _Search(cfg)
    s.rng = np.random.default_rng(seed)
    s.left = count
    claims: list[tuple[int, ...]] = []
    for _ in range(50 * count):
        if len(claims) >= count:
            break
        c = s.random_claim(cfg.cells)
        if c is not None and c not in claims:
            claims.append(c)
    return s.run(claims)


#: The store's meta key of the attacks run after a sweep (`run_attacks`).
ATTACK_META = "attack"


def run_attacks(cfg, console=None) -> dict:
    """The attacks of every (N, method, k) of a sweep ``cfg`` (an `ExperimentConfig` with
    ``attack_cells``, one k or several): N over ``attack_robots`` (default every N of the
    sweep), budget ``attack_budget``, seed the sweep's base seed, p = 0 (D_m over Nominal).
    Nominal and Oracle are left out (they ignore claims / know their truth). Returns
    {"cells": [k, ...], "budget", "seed", "rows": [...]} for the report, each row with its k."""
    from vah.methods import METHODS

    rows = []
    for n in sorted(cfg.attack_robots or cfg.robots):
        for k in cfg.attack_cells:
            for m in cfg.resolved_methods():
                if m in ("nominal", "oracle"):
                    continue
                METHODS.spec(m)
                ac = AttackConfig(
                    method=m,
                    robots=n,
                    seed=cfg.seed,
                    cells=k,
                    budget=cfg.attack_budget,
                    layout=cfg.layout,
                    rho=cfg.rho,
                    verifier=cfg.verifier,
                    max_steps=cfg.max_steps,
                    workers=cfg.workers,
                )
                r = attack(ac)
                w = r.best
                sc = scenario_for(ac.run_config())
                width = sc.layout.grid.width
                rows.append(
                    {
                        "robots": n,
                        "cells": k,
                        "method": m,
                        "t_H": r.t_H,
                        "worst_excess": w.excess,
                        "status": w.status,
                        "claim": [[c % width, c // width] for c in w.cells],
                        "evaluated": r.evaluated,
                        "exhaustive": r.exhaustive,
                    }
                )
                if console is not None:
                    console.print(
                        f"attack N = {n} k = {k} {m}: worst D_m {w.excess} ({w.status}), "
                        f"{r.evaluated} claims"
                    )
    return {
        "cells": list(cfg.attack_cells),
        "budget": cfg.attack_budget,
        "seed": cfg.seed,
        "rows": rows,
    }
