"""One repetition of a sweep, self-contained so that any executor can run it.

A repetition (N, category, rep) tries seeds attempt = 0, 1, ... until the
injection succeeds (t_H drawn, claim drawn, operator accepts). A draw that
cannot be made (``ClaimError``) or a refusing operator (``OperatorError``)
makes the attempt unsuccessful; it is counted with its cause and the next
attempt's seed is used. Redraws inside one draw (``Injection.redraws``) are
counted too. Every method then runs on that one shared t_H and claim.

The function takes and returns plain data (picklable, small) so that local
processes, threads and dask workers give the same rows.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field
from typing import Any

from vah.errors import ClaimError, ConfigError, OperatorError, RegistryError, VahError
from vah.experiments.seeds import repetition_seed

#: Metrics stored in their own columns (the paper's metrics).
METRIC_COLUMNS: tuple[str, ...] = ("soc", "soc_tv", "makespan", "coverage", "T_M", "T_V", "excess")
#: LLM counters stored in their own columns when a run reports them.
LLM_COLUMNS: tuple[str, ...] = (
    "llm_calls",
    "llm_attempts",
    "llm_invalid_answers",
    "llm_fallbacks",
    "tokens",
    "latency",
)


@dataclass(frozen=True)
class Job:
    """What an executor needs to run one repetition."""

    robots: int
    category: str
    rep: int
    base_seed: int
    methods: tuple[str, ...]
    run_fields: tuple[tuple[str, Any], ...] = ()  # extra RunConfig fields (layout, rho, ...)
    max_attempts: int = 100
    # plug-in keys (absolute .py paths or module names) every worker loads
    plugins: tuple[str, ...] = ()
    # (p, K, T) of the sweep's axes; T = 0 with one claim
    setting: tuple[float, int, int] = (0.0, 1, 0)

    @property
    def key(self) -> tuple[int, str, int, float, int, int]:
        return (self.robots, self.category, self.rep, *self.setting)


@dataclass
class RepResult:
    """A finished repetition: its injection and one row per method."""

    robots: int
    category: str
    rep: int
    status: str  # 'ok' or 'failed' (no successful injection within max_attempts)
    seed: int | None
    attempt: int
    t_H: int | None
    claim_size: int | None
    draws: int
    redraws: dict[str, int]
    error: str | None
    wall: float
    runs: list[dict[str, Any]] = field(default_factory=list)
    # an LLM operator's counters, if any
    operator_stats: dict[str, Any] = field(default_factory=dict)
    setting: tuple[float, int, int] = (0.0, 1, 0)  # the Job's (p, K, T)


def _numeric(d: dict[str, Any]) -> dict[str, float | int | None]:
    """The numeric (or None) scalar entries of a dict; lists like per-robot moves are left out."""
    return {
        k: v
        for k, v in d.items()
        if v is None or (isinstance(v, int | float) and not isinstance(v, bool))
    }


def _cause(err: Exception, limit: int = 120) -> str:
    # one short key per cause, so redraw counts aggregate over repetitions
    msg = str(err).split("\n", 1)[0]
    return f"{type(err).__name__}: {msg[:limit]}"


def _row(res: Any) -> dict[str, Any]:
    m = dict(res.metrics)
    counters = _numeric(dict(res.counters))
    allnum = {**counters, **_numeric(m)}
    if res.trace.get("true_fraction"):  # partly true claims: how close robots came to real cells
        from vah.metrics import near_real

        allnum["near_real"] = near_real(res.trace)
    row: dict[str, Any] = {
        "method": res.config.method,
        "status": res.status,
        "error": res.error,
        "wall": float(res.wall),
        "metrics": allnum,
    }
    for k in METRIC_COLUMNS:
        row[k] = m.get(k)
    for k in LLM_COLUMNS:
        row[k] = m.get(k, counters.get(k))
    return row


def _error_row(method: str, err: BaseException) -> dict[str, Any]:
    row: dict[str, Any] = {
        "method": method,
        "status": "error",
        "error": _cause(err, 1000) if isinstance(err, Exception) else repr(err),
        "wall": 0.0,
        "metrics": {},
    }
    for k in (*METRIC_COLUMNS, *LLM_COLUMNS):
        row[k] = None
    return row


def run_repetition(job: Job) -> RepResult:
    """Run every method of one repetition; never raises for a run-level failure."""
    from vah.registry import load_plugins
    from vah.runner import RunConfig, run_methods

    # once per process: a fresh worker knows the sweep's plug-in methods too
    load_plugins(job.plugins)
    t0 = time.perf_counter()
    redraws: dict[str, int] = {}
    draws = 0
    frac, n_claims, every = job.setting
    # the setting changes the run, never its seed: the repetitions of two settings share t_H and
    # claim
    fields = {
        **dict(job.run_fields),
        "true_fraction": frac,
        "claims": n_claims,
        "claim_every": every or 10,
    }
    for attempt in range(job.max_attempts):
        seed = repetition_seed(job.base_seed, job.robots, job.category, job.rep, attempt)
        cfg = RunConfig(
            robots=job.robots, seed=seed, category=job.category, method=job.methods[0], **fields
        )
        try:
            inj, results = run_methods(cfg, list(job.methods))
            rows = [_row(r) for r in results]
        except (ConfigError, RegistryError):
            raise  # a bad setting fails the whole sweep, not one repetition
        except (ClaimError, OperatorError) as err:
            draws += 1
            redraws[_cause(err)] = redraws.get(_cause(err), 0) + 1
            continue
        except Exception:
            # a method broke (a bug or an unexpected error): isolate it, keep the others
            isolated = _isolate(cfg, job.methods)
            if isolated is None:  # the injection itself failed the second time round
                draws += 1
                redraws["OperatorError/ClaimError on retry"] = (
                    redraws.get("OperatorError/ClaimError on retry", 0) + 1
                )
                continue
            inj, rows = isolated
            if inj is None:  # every method broke: keep the error rows, the injection is unknown
                return RepResult(
                    job.robots,
                    job.category,
                    job.rep,
                    "ok",
                    seed,
                    attempt,
                    None,
                    None,
                    draws + 1,
                    redraws,
                    "every method raised",
                    time.perf_counter() - t0,
                    rows,
                    setting=job.setting,
                )
        for k, v in inj.redraws.items():
            redraws[k] = redraws.get(k, 0) + int(v)
        draws += int(inj.draws)
        op_stats = ((inj.operator or {}).get("log") or {}).get("llm", {}).get("stats") or {}
        return RepResult(
            job.robots,
            job.category,
            job.rep,
            "ok",
            seed,
            attempt,
            inj.t_H,
            len(inj.claim),
            draws,
            redraws,
            None,
            time.perf_counter() - t0,
            rows,
            _numeric(dict(op_stats)),
            setting=job.setting,
        )
    return RepResult(
        job.robots,
        job.category,
        job.rep,
        "failed",
        None,
        job.max_attempts,
        None,
        None,
        draws,
        redraws,
        f"no successful injection in {job.max_attempts} attempts",
        time.perf_counter() - t0,
        [],
        setting=job.setting,
    )


def _isolate(cfg: Any, methods: tuple[str, ...]) -> tuple[Any, list[dict[str, Any]]] | None:
    """Run the methods one at a time (same seed, so the same injection) to find the failing one.

    None when the injection fails; otherwise (injection or None when every method raised, rows).
    """
    from vah.runner import run_methods

    inj, rows = None, []
    for m in methods:
        try:
            i, (res,) = run_methods(cfg.model_copy(update={"method": m}), [m])
        except (ConfigError, RegistryError):
            raise
        except (ClaimError, OperatorError):
            return None
        except (
            Exception
        ) as err:  # a VahError is a failed run; anything else is a bug, logged with its traceback
            if not isinstance(err, VahError):
                traceback.print_exc()
            rows.append(_error_row(m, err))
            continue
        inj = i
        rows.append(_row(res))
    return inj, rows
