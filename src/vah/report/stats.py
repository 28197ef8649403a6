"""Interval estimates and paired tests for the report: bootstrap CIs, and paired tests against
Naive Replan.

Every method of a repetition runs on the same t_H and claim, so comparisons are
*paired by repetition*:

- ``bootstrap_indices``: B resamples (with replacement) of a condition's
  repetitions, drawn once per (category, N) from a seed derived from the
  condition and shared by every method of it: the intervals of two methods come
  from the same resampled repetitions (paired resampling).
- ``ci_mean`` / ``ci_ccr``: percentile-bootstrap 95 % intervals of a mean and of
  CCR = 1 - sum D_m(pi) / sum D_m(naive) (paper, Eq. CCR) over those resamples.
- ``paired_test``: the Wilcoxon signed-rank test (two-sided, zero differences
  dropped, scipy) of a method's D_m against Naive Replan's on the same repetitions,
  and ``holm``: Holm's step-down adjustment of a family of p-values.

Same rows -> same numbers: the seed is a pure function of the condition.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence

import numpy as np

#: Bootstrap resamples per condition.
B = 2000
#: Two-sided level of every interval.
LEVEL = 0.95
#: Base seed of the bootstrap (documented in report.md).
BOOT_SEED = 20240


def condition_seed(category: str, n: int) -> int:
    """A stable seed per (category, N): crc32 is the same in every process and Python version."""
    return BOOT_SEED + zlib.crc32(f"{category}:{n}".encode())


def bootstrap_indices(n_reps: int, seed: int, b: int = B) -> np.ndarray:
    """A (b, n_reps) matrix of resampled positions 0..n_reps-1 (empty when n_reps is 0)."""
    if n_reps == 0:
        return np.zeros((b, 0), dtype=np.int64)
    return np.random.default_rng(seed).integers(0, n_reps, size=(b, n_reps))


def _percentiles(xs: np.ndarray) -> tuple[float | None, float | None]:
    xs = xs[np.isfinite(xs)]
    if xs.size == 0:
        return None, None
    a = (1 - LEVEL) / 2
    lo, hi = np.quantile(xs, [a, 1 - a])
    return float(lo), float(hi)


def ci_mean(values: Sequence[float | None], idx: np.ndarray) -> tuple[float | None, float | None]:
    """95 % interval of the mean of ``values`` (one per repetition, None = no value) over ``idx``.

    A resample's mean is over its non-missing values; a resample with none is left out.
    With fewer than two values there is no interval.
    """
    v = np.array([np.nan if x is None else float(x) for x in values], dtype=float)
    if np.count_nonzero(np.isfinite(v)) < 2:
        return None, None
    s = v[idx]
    ok = np.isfinite(s)
    cnt = ok.sum(axis=1)
    tot = np.where(ok, s, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)
    return _percentiles(means)


def ci_ccr(
    d_method: Sequence[float | None], d_naive: Sequence[float | None], idx: np.ndarray
) -> tuple[float | None, float | None]:
    """95 % interval of CCR over ``idx``; the inputs are aligned by repetition (None = no pair).

    A resample sums D_m over its complete pairs; one with sum D_m(naive) = 0 is left out.
    """
    m = np.array([np.nan if v is None else float(v) for v in d_method], dtype=float)
    r = np.array([np.nan if v is None else float(v) for v in d_naive], dtype=float)
    ok = np.isfinite(m) & np.isfinite(r)
    if np.count_nonzero(ok) < 2:
        return None, None
    m, r = np.where(ok, m, 0.0), np.where(ok, r, 0.0)
    num, den = m[idx].sum(axis=1), r[idx].sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        vals = np.where(den != 0, 1.0 - num / np.where(den != 0, den, 1.0), np.nan)
    return _percentiles(vals)


def paired_test(x: Sequence[float], y: Sequence[float]) -> dict:
    """Wilcoxon signed-rank test of x against y (paired); n, median of x - y, statistic, p.

    p is None when the test is undefined (fewer than one non-zero difference).
    """
    from scipy.stats import wilcoxon

    d = np.asarray(x, dtype=float) - np.asarray(y, dtype=float)
    out = {
        "n": int(d.size),
        "median_diff": float(np.median(d)) if d.size else None,
        "stat": None,
        "p": None,
        "nonzero": int(np.count_nonzero(d)),
    }
    if out["nonzero"] == 0:
        return out
    res = wilcoxon(x, y, zero_method="wilcox", alternative="two-sided")
    p = float(res.pvalue)
    out["stat"], out["p"] = float(res.statistic), None if math.isnan(p) else p
    return out


def holm(pvalues: Sequence[float | None]) -> list[float | None]:
    """Holm's step-down adjusted p-values (family-wise error), None left as None."""
    items = sorted((p, k) for k, p in enumerate(pvalues) if p is not None)
    m = len(items)
    out: list[float | None] = [None] * len(pvalues)
    run = 0.0
    for rank, (p, k) in enumerate(items):
        run = max(run, min(1.0, (m - rank) * p))
        out[k] = run
    return out
