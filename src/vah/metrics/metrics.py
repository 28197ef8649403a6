"""The paper's metrics (section Metrics; SPEC.md / Metrics), computed from a trace.

T_M: the first step at which every job is delivered; T_V: the first step at or
after t_H (with repeated claims: after the last claim made) at which X_t is empty
(None when never). X is the union of every claim made (the trace's ``injections``). Both are
absolute step numbers; costs count from t_H (from 0 without a claim).

- c(pi_i): moves (not waits) of robot i in [t_H, T_M]; SOC = sum_i c(pi_i).
- SOC(T_V): moves up to max(T_M, T_V).
- makespan = T_M - t_H.
- coverage = |observed cells of X| / |X| at max(T_M, T_V) (at T_M when T_V is None).
- D_m(pi) = sum_i max(0, c(pi_i) - c(pi_i^nom)).
- CCR = 1 - sum_m D_m(pi) / sum_m D_m(pi^naive), None when undefined.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence


def _moves(steps: list[dict], t_from: int, t_to: int, n: int) -> list[int]:
    out = [0] * n
    for k in range(t_from + 1, min(t_to, len(steps) - 1) + 1):
        a, b = steps[k - 1]["positions"], steps[k]["positions"]
        for i in range(n):
            if a[i] != b[i]:
                out[i] += 1
    return out


def run_metrics(trace: dict) -> dict:
    """SOC, SOC(T_V), makespan, coverage, T_M, T_V and per-robot moves of one run."""
    steps = trace["steps"]
    n = len(trace["robots"])
    t_h = trace.get("t_H")
    t0 = 0 if t_h is None else t_h
    t_m = next((s["t"] for s in steps if s["t"] >= t0 and all(s["delivered"])), None)
    claim = trace.get("claim") or []
    t_last = t0
    injections = trace.get("injections") or []
    if len(injections) > 1:  # repeated claims: X is their union, verified after the last one
        claim = sorted({tuple(c) for inj in injections for c in inj["cells"]})
        t_last = max(inj["t"] for inj in injections)
    t_v = None
    if claim:
        t_v = next((s["t"] for s in steps if s["t"] >= t_last and not s["unresolved"]), None)
    if t_m is None:
        return {
            "soc": None,
            "soc_tv": None,
            "makespan": None,
            "coverage": None,
            "T_M": None,
            "T_V": t_v,
            "moves": None,
        }
    moves = _moves(steps, t0, t_m, n)
    t_end = max(t_m, t_v) if t_v is not None else t_m
    moves_tv = _moves(steps, t0, t_end, n)
    coverage = None
    if claim:
        left = len(steps[min(t_end, len(steps) - 1)]["unresolved"])
        coverage = (len(claim) - left) / len(claim)
    return {
        "soc": sum(moves),
        "soc_tv": sum(moves_tv),
        "makespan": t_m - t0,
        "coverage": coverage,
        "T_M": t_m,
        "T_V": t_v,
        "moves": moves,
    }


def excess(moves: Sequence[int], nominal_moves: Sequence[int]) -> int:
    """D_m(pi) = sum_i max(0, c(pi_i) - c(pi_i^nom))."""
    return sum(max(0, a - b) for a, b in zip(moves, nominal_moves, strict=True))


def ccr(d_method: Iterable[int | None], d_naive: Iterable[int | None]) -> float | None:
    """CCR over a condition's runs; None when the denominator is 0 or a cost is missing."""
    dm, dn = list(d_method), list(d_naive)
    if not dm or len(dm) != len(dn) or any(v is None for v in dm) or any(v is None for v in dn):
        return None
    # no cost is None here; the comprehensions only tell the type checker so
    den = sum(v for v in dn if v is not None)
    if den == 0:
        return None
    return 1.0 - sum(v for v in dm if v is not None) / den


def near_real(trace: dict) -> int:
    """Robots that ever stood 4-adjacent to a real obstacle among the claimed cells (partly true
    claims), from the step its claim was made on: how close each method lets its robots come to
    what is really there. 0 when no claimed cell is real."""
    injections = trace.get("injections") or (
        [{"t": trace["t_H"], "real": trace.get("real") or []}]
        if trace.get("t_H") is not None
        else []
    )
    real = [
        (int(inj["t"]), {(int(x), int(y)) for x, y in inj.get("real") or []}) for inj in injections
    ]
    real = [(t, cells) for t, cells in real if cells]
    if not real:
        return 0
    near = [
        (t, {(x + dx, y + dy) for x, y in cells for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))})
        for t, cells in real
    ]
    seen: set[int] = set()
    for s in trace["steps"]:
        for t, ring in near:
            if s["t"] >= t:
                seen.update(i for i, (x, y) in enumerate(s["positions"]) if (x, y) in ring)
    return len(seen)
