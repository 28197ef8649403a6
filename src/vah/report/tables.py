"""The paper's tables as pure functions of run rows (dicts as stored by the results store).

A row needs: ``robots``, ``category``, ``rep``, ``method``, ``status`` and the
metric keys ``soc``, ``soc_tv``, ``makespan``, ``coverage``, ``excess``
(None when the run did not finish).

- CCR per (category, N, method) over the condition's repetitions, paired by
  repetition with Naive Replan: 1 - sum D_m(pi) / sum D_m(naive)
  (`vah.metrics.ccr`); None (a dash) when undefined: the denominator is 0, or
  a run of the method or of Naive did not finish (Kill).
- Coverage: the mean over the finished runs of |observed X| / |X|.
- Summary: runs = finished runs; means and sample standard deviations
  (ddof = 1; None with fewer than two runs) of SOC and makespan, the mean of
  SOC(T_V); and for SOC, makespan, T_M, T_V and D_m (``excess``) the mean, its
  n and a 95 % bootstrap interval.
- Intervals (``ci_low``, ``ci_high``): percentile bootstrap over the
  condition's repetitions, B = 2000 resamples drawn once per condition and
  shared by every method (paired, `vah.report.stats`); None with fewer than
  two values.
- Runs: one row per repetition and method (``runs_table``).
Every table is sorted category (paper order), N, method (given order).
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from vah.experiments.config import PAPER_CATEGORIES, PAPER_METHODS
from vah.metrics import ccr as ccr_of
from vah.report.stats import bootstrap_indices, ci_ccr, ci_mean, condition_seed

Row = dict[str, Any]

#: How the report names the methods: the paper's names, but its "Ours" is VAH here, since
#: vah-plus is this project's own method.
DISPLAY: dict[str, str] = {
    "nominal": "Nominal",
    "naive": "Naive",
    "verify-min": "Verify-Min",
    "verify-all": "Verify-All",
    "rule-vah": "Rule Based VAH",
    "vah": "VAH",
    "vah-plus": "vah-plus",
    "oracle": "Oracle",
}


def display(method: str) -> str:
    return DISPLAY.get(method, method)


def _cat_key(c: str) -> tuple[int, str]:
    return (PAPER_CATEGORIES.index(c), c) if c in PAPER_CATEGORIES else (len(PAPER_CATEGORIES), c)


def method_order(rows: Iterable[Row], methods: Sequence[str] | None = None) -> list[str]:
    """The given methods first (in order), then any others in the paper's order, then by name."""
    seen = {r["method"] for r in rows}
    out = [m for m in (methods or ()) if m in seen]
    rest = sorted(
        seen - set(out), key=lambda m: (PAPER_METHODS.index(m) if m in PAPER_METHODS else 99, m)
    )
    return out + rest


def conditions(rows: Iterable[Row]) -> list[tuple[str, int]]:
    """Every (category, N) present, in the paper's order (run rows say ``robots``, table rows
    ``N``)."""
    return sorted(
        {(r["category"], int(r["robots"] if "robots" in r else r["N"])) for r in rows},
        key=lambda cn: (_cat_key(cn[0]), cn[1]),
    )


def _by(rows: Iterable[Row]) -> dict[tuple[str, int, str], list[Row]]:
    out: dict[tuple[str, int, str], list[Row]] = defaultdict(list)
    for r in rows:
        out[(r["category"], int(r["robots"]), r["method"])].append(r)
    for v in out.values():
        v.sort(key=lambda r: r["rep"])
    return out


def _finished(rs: Iterable[Row]) -> list[Row]:
    return [r for r in rs if r.get("status") == "ok" and r.get("soc") is not None]


def _mean(xs: Sequence[float]) -> float | None:
    return math.fsum(xs) / len(xs) if xs else None


def _std(xs: Sequence[float]) -> float | None:
    return statistics.stdev(xs) if len(xs) >= 2 else None


def _universe(rows: Sequence[Row], cat: str, n: int) -> tuple[list[int], np.ndarray]:
    """The condition's repetitions (sorted) and its shared bootstrap resamples of them."""
    reps = sorted({int(r["rep"]) for r in rows if r["category"] == cat and int(r["robots"]) == n})
    return reps, bootstrap_indices(len(reps), condition_seed(cat, n))


def ccr_table(
    rows: Sequence[Row], methods: Sequence[str] | None = None, reference: str = "naive"
) -> list[Row]:
    """(category, N, method, ccr, n, ci_low, ci_high) for every method except the reference."""
    by = _by(rows)
    out = []
    for cat, n in conditions(rows):
        universe, idx = _universe(rows, cat, n)
        ref = {r["rep"]: r.get("excess") for r in by.get((cat, n, reference), [])}
        for m in method_order(rows, methods):
            if m == reference:
                continue
            mine = {r["rep"]: r.get("excess") for r in by.get((cat, n, m), [])}
            reps = sorted(set(ref) & set(mine))  # paired by repetition: the same t_H and X
            value = ccr_of([mine[k] for k in reps], [ref[k] for k in reps]) if reps else None
            lo = hi = None
            if value is not None:
                lo, hi = ci_ccr(
                    [mine.get(k) if k in ref else None for k in universe],
                    [ref.get(k) if k in mine else None for k in universe],
                    idx,
                )
            out.append(
                {
                    "category": cat,
                    "N": n,
                    "method": m,
                    "ccr": value,
                    "n": len(reps),
                    "ci_low": lo,
                    "ci_high": hi,
                }
            )
    return out


def coverage_table(rows: Sequence[Row], methods: Sequence[str] | None = None) -> list[Row]:
    """(category, N, method, coverage, n, ci_low, ci_high): the mean coverage over finished runs."""
    by = _by(rows)
    out = []
    for cat, n in conditions(rows):
        universe, idx = _universe(rows, cat, n)
        for m in method_order(rows, methods):
            per = {
                r["rep"]: float(r["coverage"])
                for r in _finished(by.get((cat, n, m), []))
                if r.get("coverage") is not None
            }
            cov = list(per.values())
            lo, hi = ci_mean([per.get(k) for k in universe], idx)
            out.append(
                {
                    "category": cat,
                    "N": n,
                    "method": m,
                    "coverage": _mean(cov),
                    "n": len(cov),
                    "ci_low": lo,
                    "ci_high": hi,
                }
            )
    return out


def summary_table(rows: Sequence[Row], methods: Sequence[str] | None = None) -> list[Row]:
    """(category, N, method, runs, soc_mean, soc_std, makespan_mean, makespan_std, soc_tv_mean)."""
    by = _by(rows)
    out = []
    for cat, n in conditions(rows):
        for m in method_order(rows, methods):
            fin = _finished(by.get((cat, n, m), []))
            soc = [float(r["soc"]) for r in fin]
            mk = [float(r["makespan"]) for r in fin if r.get("makespan") is not None]
            tv = [float(r["soc_tv"]) for r in fin if r.get("soc_tv") is not None]
            row = {
                "category": cat,
                "N": n,
                "method": m,
                "runs": len(fin),
                "infeasible": sum(
                    1 for r in by.get((cat, n, m), []) if r.get("status") == "infeasible"
                ),
                "soc_mean": _mean(soc),
                "soc_std": _std(soc),
                "makespan_mean": _mean(mk),
                "makespan_std": _std(mk),
                "soc_tv_mean": _mean(tv),
            }
            universe, idx = _universe(rows, cat, n)
            per_rep = {r["rep"]: r for r in fin}
            for key in CI_METRICS:
                vals = [
                    None
                    if k not in per_rep or per_rep[k].get(key) is None
                    else float(per_rep[k][key])
                    for k in universe
                ]
                have = [v for v in vals if v is not None]
                lo, hi = ci_mean(vals, idx)
                row.update({f"{key}_n": len(have), f"{key}_ci_low": lo, f"{key}_ci_high": hi})
                row.setdefault(f"{key}_mean", _mean(have))
            out.append(row)
    return out


#: Metrics with a mean, n and 95 % interval in summary.csv (``excess`` is D_m).
CI_METRICS: tuple[str, ...] = ("soc", "makespan", "T_M", "T_V", "excess", "soc_tv")
#: The columns of runs.csv: one row per repetition and method.
RUNS_COLUMNS = (
    "category",
    "N",
    "rep",
    "method",
    "seed",
    "t_H",
    "claim_size",
    "status",
    "soc",
    "soc_tv",
    "makespan",
    "coverage",
    "T_M",
    "T_V",
    "excess",
    "redraws",
    "error",
)


def runs_table(
    rows: Sequence[Row], reps: Sequence[Row] = (), methods: Sequence[str] | None = None
) -> list[Row]:
    """One row per stored (repetition, method); ``redraws`` counts the repetition's redraws."""
    redraws = {
        (r["category"], int(r["robots"]), int(r["rep"])): int(
            sum((r.get("redraws") or {}).values())
        )
        for r in reps
    }
    order = {m: k for k, m in enumerate(method_order(rows, methods))}
    out = []
    for r in sorted(
        rows,
        key=lambda r: (
            _cat_key(r["category"]),
            int(r["robots"]),
            int(r["rep"]),
            order.get(r["method"], 99),
        ),
    ):
        d = {c: r.get(c) for c in RUNS_COLUMNS}
        d["N"] = int(r["robots"])
        d["redraws"] = redraws.get((r["category"], int(r["robots"]), int(r["rep"])))
        out.append(d)
    return out


CCR_COLUMNS = ("category", "N", "method", "ccr", "n", "ci_low", "ci_high")
COVERAGE_COLUMNS = ("category", "N", "method", "coverage", "n", "ci_low", "ci_high")
SUMMARY_COLUMNS = (
    "category",
    "N",
    "method",
    "runs",
    "soc_mean",
    "soc_std",
    "makespan_mean",
    "makespan_std",
    "soc_tv_mean",
    *(
        f"{k}_{s}"
        for k in CI_METRICS
        for s in ("mean", "n", "ci_low", "ci_high")
        if f"{k}_{s}" not in ("soc_mean", "makespan_mean", "soc_tv_mean")
    ),
    "infeasible",
)


def row_setting(r: Row) -> tuple[float, int, int]:
    """The (p, K, T) of a stored row (rows written before the axes: the paper's)."""
    return (
        float(r.get("true_fraction") or 0.0),
        int(r.get("claims") or 1),
        int(r.get("claim_every") or 0),
    )


def by_setting(rows: Sequence[Row]) -> dict[tuple[float, int, int], list[Row]]:
    """Rows split by setting, settings sorted (p, K, T)."""
    out: dict[tuple[float, int, int], list[Row]] = defaultdict(list)
    for r in rows:
        out[row_setting(r)].append(r)
    return dict(sorted(out.items()))


def csv_text(table: Sequence[Row], columns: Sequence[str]) -> str:
    """CSV with a header; None is an empty field, floats with 6 decimals (stable across runs)."""

    def cell(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return f"{v:.6f}"
        return str(v)

    lines = [",".join(columns)]
    lines += [",".join(cell(r.get(c)) for c in columns) for r in table]
    return "\n".join(lines) + "\n"
