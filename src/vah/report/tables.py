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
  SOC(T_V).
Every table is sorted category (paper order), N, method (given order).
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

from vah.experiments.config import PAPER_CATEGORIES, PAPER_METHODS
from vah.metrics import ccr as ccr_of

Row = dict[str, Any]

#: How the paper's tables name the methods.
DISPLAY: dict[str, str] = {
    "nominal": "Nominal", "naive": "Naive", "verify-min": "Verify-Min", "verify-all": "Verify-All",
    "rule-vah": "Rule Based VAH", "vah": "Ours",
}


def display(method: str) -> str:
    return DISPLAY.get(method, method)


def _cat_key(c: str) -> tuple[int, str]:
    return (PAPER_CATEGORIES.index(c), c) if c in PAPER_CATEGORIES else (len(PAPER_CATEGORIES), c)


def method_order(rows: Iterable[Row], methods: Sequence[str] | None = None) -> list[str]:
    """The given methods first (in order), then any others in the paper's order, then by name."""
    seen = {r["method"] for r in rows}
    out = [m for m in (methods or ()) if m in seen]
    rest = sorted(seen - set(out), key=lambda m: (PAPER_METHODS.index(m) if m in PAPER_METHODS else 99, m))
    return out + rest


def conditions(rows: Iterable[Row]) -> list[tuple[str, int]]:
    """Every (category, N) present, in the paper's order (run rows say ``robots``, table rows ``N``)."""
    return sorted({(r["category"], int(r["robots"] if "robots" in r else r["N"])) for r in rows}, key=lambda cn: (_cat_key(cn[0]), cn[1]))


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


def ccr_table(rows: Sequence[Row], methods: Sequence[str] | None = None, reference: str = "naive") -> list[Row]:
    """(category, N, method, ccr) for every method except the reference, per condition."""
    by = _by(rows)
    out = []
    for cat, n in conditions(rows):
        ref = {r["rep"]: r.get("excess") for r in by.get((cat, n, reference), [])}
        for m in method_order(rows, methods):
            if m == reference:
                continue
            mine = {r["rep"]: r.get("excess") for r in by.get((cat, n, m), [])}
            reps = sorted(set(ref) & set(mine))  # paired by repetition: the same t_H and X
            value = ccr_of([mine[k] for k in reps], [ref[k] for k in reps]) if reps else None
            out.append({"category": cat, "N": n, "method": m, "ccr": value})
    return out


def coverage_table(rows: Sequence[Row], methods: Sequence[str] | None = None) -> list[Row]:
    """(category, N, method, coverage): the mean coverage over finished runs (None when none)."""
    by = _by(rows)
    out = []
    for cat, n in conditions(rows):
        for m in method_order(rows, methods):
            cov = [float(r["coverage"]) for r in _finished(by.get((cat, n, m), [])) if r.get("coverage") is not None]
            out.append({"category": cat, "N": n, "method": m, "coverage": _mean(cov)})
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
            out.append({
                "category": cat, "N": n, "method": m, "runs": len(fin),
                "soc_mean": _mean(soc), "soc_std": _std(soc),
                "makespan_mean": _mean(mk), "makespan_std": _std(mk), "soc_tv_mean": _mean(tv),
            })
    return out


CCR_COLUMNS = ("category", "N", "method", "ccr")
COVERAGE_COLUMNS = ("category", "N", "method", "coverage")
SUMMARY_COLUMNS = ("category", "N", "method", "runs", "soc_mean", "soc_std", "makespan_mean", "makespan_std",
                   "soc_tv_mean")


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
