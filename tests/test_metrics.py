"""Metrics on hand-built traces with known answers."""

from __future__ import annotations

from vah.metrics import ccr, excess, run_metrics


def _trace(positions, delivered, unresolved, t_h=1, claim=((5, 5), (6, 6))):
    steps = [
        {"t": k, "positions": p, "delivered": d, "unresolved": u, "carrying": [False] * len(p)}
        for k, (p, d, u) in enumerate(zip(positions, delivered, unresolved, strict=True))
    ]
    return {
        "steps": steps,
        "robots": [{}] * len(positions[0]),
        "t_H": t_h,
        "claim": [list(c) for c in claim],
    }


def test_soc_makespan_coverage_tv():
    pos = [
        [[0, 0], [5, 0]],
        [[1, 0], [5, 0]],
        [[1, 0], [5, 1]],
        [[2, 0], [5, 1]],
        [[3, 0], [5, 1]],
        [[3, 1], [5, 1]],
    ]
    dl = [[False, False], [False, False], [False, True], [True, True], [True, True], [True, True]]
    un = [[], [[5, 5], [6, 6]], [[6, 6]], [[6, 6]], [[6, 6]], []]
    m = run_metrics(_trace(pos, dl, un))
    assert m["T_M"] == 3 and m["makespan"] == 2
    assert m["moves"] == [1, 1] and m["soc"] == 2  # moves in [t_H, T_M]
    assert m["T_V"] == 5 and m["soc_tv"] == 4  # up to max(T_M, T_V)
    assert m["coverage"] == 1.0


def test_coverage_at_tm_when_never_verified():
    pos = [[[0, 0]], [[1, 0]], [[2, 0]]]
    dl = [[False], [False], [True]]
    un = [[], [[5, 5], [6, 6]], [[6, 6]]]
    m = run_metrics(_trace(pos, dl, un))
    assert m["T_V"] is None and m["coverage"] == 0.5 and m["soc"] == 1


def test_excess_and_ccr():
    assert excess([5, 3, 9], [4, 4, 4]) == 1 + 0 + 5
    assert ccr([0, 0], [4, 6]) == 1.0
    assert ccr([10, 5], [5, 5]) == -0.5
    assert ccr([1], [0]) is None  # denominator 0: undefined, not 0
    assert ccr([1, 2], [3, None]) is None  # Naive could not finish (Kill)
