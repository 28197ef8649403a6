"""Report tables (issue 7) on hand-made rows with known answers, and a report from a hand-made store."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from vah.experiments import RepResult, ResultsStore
from vah.report import ccr_table, coverage_table, csv_text, summary_table, write_report
from vah.report.build import ccr_markdown, coverage_markdown
from vah.report.tables import CCR_COLUMNS, SUMMARY_COLUMNS


def row(cat: str, n: int, rep: int, method: str, excess: int | None, soc: int | None = 100,
        makespan: int | None = 40, soc_tv: int | None = None, coverage: float | None = None,
        status: str = "ok") -> dict:
    if status != "ok":
        soc = makespan = soc_tv = coverage = excess = None
    return {"category": cat, "robots": n, "rep": rep, "method": method, "status": status, "excess": excess,
            "soc": soc, "makespan": makespan, "soc_tv": soc if soc_tv is None else soc_tv, "coverage": coverage}


ROWS = [
    # Low, N = 3: CCR(verify-min) = 1 - (15 + 45) / (10 + 20) = -1; CCR(vah) = 1 - 3 / 30 = 0.9
    row("low", 3, 0, "naive", 10, soc=110, coverage=0.25),
    row("low", 3, 1, "naive", 20, soc=120, coverage=0.75),
    row("low", 3, 0, "verify-min", 15, soc=100, makespan=40, soc_tv=100, coverage=1.0),
    row("low", 3, 1, "verify-min", 45, soc=110, makespan=44, soc_tv=120, coverage=0.5),
    row("low", 3, 0, "vah", 0, coverage=1.0),
    row("low", 3, 1, "vah", 3, coverage=1.0),
    # High, N = 3: Naive has no excess at all -> the denominator is 0 -> undefined
    row("high", 3, 0, "naive", 0),
    row("high", 3, 0, "verify-min", 4),
    row("high", 3, 0, "vah", 0),
    # Mixed, N = 3: vah only stored for rep 0 -> paired on rep 0 only: 1 - 5 / 10 = 0.5
    row("mixed", 3, 0, "naive", 10),
    row("mixed", 3, 1, "naive", 30),
    row("mixed", 3, 0, "vah", 5),
    # Kill, N = 3: Naive cannot finish -> undefined; the method's coverage still counts
    row("kill", 3, 0, "naive", None, status="infeasible"),
    row("kill", 3, 0, "verify-min", 7, coverage=1.0),
    row("kill", 3, 0, "vah", 2, coverage=0.5),
    # Low, N = 12 (the coverage table's N): a failed run does not count towards coverage
    row("low", 12, 0, "naive", 8, coverage=0.5),
    row("low", 12, 0, "vah", None, status="failed"),
    row("low", 12, 1, "naive", 8, coverage=1.0),
    row("low", 12, 1, "vah", 1, coverage=1.0),
]
METHODS = ["naive", "verify-min", "vah"]


def _get(table: list[dict], cat: str, n: int, method: str, key: str):
    (hit,) = [r for r in table if (r["category"], r["N"], r["method"]) == (cat, n, method)]
    return hit[key]


def test_ccr_table_known_answers() -> None:
    t = ccr_table(ROWS, METHODS)
    assert _get(t, "low", 3, "verify-min", "ccr") == pytest.approx(-1.0)
    assert _get(t, "low", 3, "vah", "ccr") == pytest.approx(0.9)
    assert _get(t, "high", 3, "vah", "ccr") is None  # denominator 0
    assert _get(t, "mixed", 3, "vah", "ccr") == pytest.approx(0.5)
    assert _get(t, "mixed", 3, "verify-min", "ccr") is None  # no runs at all
    assert _get(t, "kill", 3, "vah", "ccr") is None  # Naive infeasible
    assert _get(t, "low", 12, "vah", "ccr") is None  # one of the method's runs failed
    assert all(r["method"] != "naive" for r in t)
    # paper order: categories low, high, mixed, kill; N ascending; methods as given
    assert [(r["category"], r["N"]) for r in t][::2] == [("low", 3), ("low", 12), ("high", 3), ("mixed", 3), ("kill", 3)]
    text = csv_text(t, CCR_COLUMNS)
    assert text.splitlines()[0] == "category,N,method,ccr"
    assert "low,3,verify-min,-1.000000" in text and "kill,3,vah," in text.splitlines()


def test_coverage_table_known_answers() -> None:
    t = coverage_table(ROWS, METHODS)
    assert _get(t, "low", 3, "verify-min", "coverage") == pytest.approx(0.75)
    assert _get(t, "low", 3, "naive", "coverage") == pytest.approx(0.5)
    assert _get(t, "kill", 3, "naive", "coverage") is None
    assert _get(t, "kill", 3, "vah", "coverage") == pytest.approx(0.5)
    assert _get(t, "low", 12, "vah", "coverage") == pytest.approx(1.0)  # the failed run is left out
    md = "\n".join(coverage_markdown(t, METHODS, 12))
    assert "| Scenario | Naive | Verify-Min | Ours |" in md and "| Low | 75% | — | 100% |" in md


def test_summary_table_known_answers() -> None:
    t = summary_table(ROWS, METHODS)
    r = next(x for x in t if (x["category"], x["N"], x["method"]) == ("low", 3, "verify-min"))
    assert r["runs"] == 2
    assert r["soc_mean"] == pytest.approx(105.0) and r["soc_std"] == pytest.approx(math.sqrt(50))
    assert r["makespan_mean"] == pytest.approx(42.0) and r["makespan_std"] == pytest.approx(math.sqrt(8))
    assert r["soc_tv_mean"] == pytest.approx(110.0)
    k = next(x for x in t if (x["category"], x["N"], x["method"]) == ("kill", 3, "naive"))
    assert k["runs"] == 0 and k["soc_mean"] is None and k["soc_std"] is None
    one = next(x for x in t if (x["category"], x["N"], x["method"]) == ("high", 3, "vah"))
    assert one["runs"] == 1 and one["soc_std"] is None  # a sample std needs two runs
    assert csv_text(t, SUMMARY_COLUMNS).splitlines()[0] == (
        "category,N,method,runs,soc_mean,soc_std,makespan_mean,makespan_std,soc_tv_mean")


def test_ccr_markdown_is_laid_out_like_the_paper() -> None:
    md = ccr_markdown(ccr_table(ROWS, METHODS), METHODS)
    assert md[0] == "| Scenario | N | Verify-Min | Ours |"
    assert md[2] == "| Low | 3 | -1.00 | 0.90 |"
    assert md[3] == "|  | 12 | — | — |"  # the category is written once per block


def _store(tmp: Path) -> Path:
    reps: dict[tuple, RepResult] = {}
    for r in ROWS:
        key = (r["robots"], r["category"], r["rep"])
        op = {"llm_calls": 1, "llm_attempts": 2, "tokens": 50} if key == (3, "low", 0) else {}
        rr = reps.setdefault(key, RepResult(r["robots"], r["category"], r["rep"], "ok", 1000 + r["rep"], 0, None,
                                            3, 2, {"Naive Replan would be infeasible": 1}, None, 0.1,
                                            operator_stats=op))
        m = {k: r[k] for k in ("soc", "soc_tv", "makespan", "coverage", "excess")}
        rr.runs.append({"method": r["method"], "status": r["status"], "error": "boom" if r["status"] == "failed" else None,
                        "wall": 0.01, "metrics": {**m, "llm_calls": 2} if r["method"] == "vah" else m,
                        "T_M": None, "T_V": None, "llm_calls": 2 if r["method"] == "vah" else None,
                        "llm_attempts": None, "llm_invalid_answers": None, "llm_fallbacks": None, "tokens": None,
                        "latency": None, **m})
    with ResultsStore(tmp) as st:
        st.set_meta("identity", json.dumps({"methods": METHODS, "robots": [3, 12], "reps": 2, "seed": 0}))
        for rr in reps.values():
            assert st.add(rr, "test")
            assert not st.add(rr, "test")  # a stored repetition is never added twice
    return tmp


def test_write_report_from_a_store(tmp_path: Path) -> None:
    d = _store(tmp_path / "r")
    files = write_report(d)
    for name in ("ccr.csv", "coverage.csv", "summary.csv", "report.md", "figures/soc_makespan.png",
                 "figures/soc_makespan.pdf", "figures/mixed_soc_tm_tv.png", "figures/mixed_soc_tm_tv.pdf"):
        assert name in files and files[name].stat().st_size > 0, name
    assert (d / "ccr.csv").read_text() == csv_text(ccr_table(ROWS, METHODS), CCR_COLUMNS)
    md = (d / "report.md").read_text()
    assert "## Coverage at N = 12" in md
    assert "1 failed run(s)" in md and "1 infeasible run(s)" in md and "boom" in md
    assert "Naive Replan would be infeasible: 2" in md  # redraws summed per condition (low, 3: two reps)
    assert "| Ours | 14 |" in md  # LLM calls summed: 7 stored vah runs with a counter of 2 each
    assert "| Operator (successful injections) | 1 | 2 | — | — | 50 | — |" in md
    assert "figures/snapshot.png" not in md  # no repetition with a t_H to re-run
