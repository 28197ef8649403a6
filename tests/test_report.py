"""Report tables (issue 7) on hand-made rows with known answers, and a report from a hand-made
store."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from vah.experiments import RepResult, ResultsStore
from vah.report import ccr_table, coverage_table, csv_text, summary_table, write_report
from vah.report.build import ccr_markdown, coverage_markdown
from vah.report.tables import CCR_COLUMNS, SUMMARY_COLUMNS


def row(
    cat: str,
    n: int,
    rep: int,
    method: str,
    excess: int | None,
    soc: int | None = 100,
    makespan: int | None = 40,
    soc_tv: int | None = None,
    coverage: float | None = None,
    status: str = "ok",
) -> dict:
    if status != "ok":
        soc = makespan = soc_tv = coverage = excess = None
    return {
        "category": cat,
        "robots": n,
        "rep": rep,
        "method": method,
        "status": status,
        "excess": excess,
        "soc": soc,
        "makespan": makespan,
        "soc_tv": soc if soc_tv is None else soc_tv,
        "coverage": coverage,
    }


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
    assert [(r["category"], r["N"]) for r in t][::2] == [
        ("low", 3),
        ("low", 12),
        ("high", 3),
        ("mixed", 3),
        ("kill", 3),
    ]
    text = csv_text(t, CCR_COLUMNS)
    assert text.splitlines()[0] == "category,N,method,ccr,n,ci_low,ci_high"
    # the interval of two repetitions: their resamples give -0.5 ({0, 0}), -1 and -1.25 ({1, 1})
    assert "low,3,verify-min,-1.000000,2,-1.250000,-0.500000" in text.splitlines()
    assert "kill,3,vah,,1,," in text.splitlines()  # undefined CCR: no interval either
    assert "mixed,3,vah,0.500000,1,," in text.splitlines()  # one pair: no interval


def test_intervals_are_paired_seeded_and_contain_the_estimate() -> None:
    from vah.report.stats import bootstrap_indices, ci_mean, condition_seed

    rows = [
        row("low", 6, k, m, e, soc=100 + 3 * k + (10 if m == "vah" else 0), coverage=c)
        for k in range(12)
        for m, e, c in (("naive", 10 + k, 0.5 + k / 40), ("vah", k % 4, 1.0))
    ]
    a, b = ccr_table(rows, ["naive", "vah"]), ccr_table(list(reversed(rows)), ["naive", "vah"])
    assert a == b  # a pure function of the rows, whatever their order
    (r,) = a
    assert r["n"] == 12 and r["ci_low"] <= r["ccr"] <= r["ci_high"] and r["ci_low"] < r["ci_high"]
    cov = {x["method"]: x for x in coverage_table(rows, ["naive", "vah"])}
    assert cov["vah"]["ci_low"] == cov["vah"]["ci_high"] == 1.0  # no spread, no width
    assert cov["naive"]["ci_low"] < cov["naive"]["coverage"] < cov["naive"]["ci_high"]
    s = {x["method"]: x for x in summary_table(rows, ["naive", "vah"])}
    # paired resampling: vah's SOC is naive's + 10 in every repetition, so its interval is shifted
    # by 10 exactly
    assert s["vah"]["soc_ci_low"] == pytest.approx(s["naive"]["soc_ci_low"] + 10)
    assert s["vah"]["soc_ci_high"] == pytest.approx(s["naive"]["soc_ci_high"] + 10)
    assert s["vah"]["excess_n"] == 12 and s["vah"]["T_V_n"] == 0 and s["vah"]["T_V_ci_low"] is None
    idx = bootstrap_indices(12, condition_seed("low", 6))
    assert (idx == bootstrap_indices(12, condition_seed("low", 6))).all() and idx.shape == (
        2000,
        12,
    )
    assert ci_mean([1.0, None], idx[:, :2]) == (None, None)


def test_paired_test_and_holm() -> None:
    from vah.report.stats import holm, paired_test

    t = paired_test([1, 2, 3, 4, 5, 6, 7, 8], [11, 12, 13, 14, 15, 16, 17, 18])
    assert t["n"] == 8 and t["median_diff"] == -10 and t["p"] < 0.01
    assert paired_test([1, 2], [1, 2])["p"] is None  # no non-zero difference: undefined
    assert holm([0.01, None, 0.04, 0.03]) == [
        pytest.approx(0.03),
        None,
        pytest.approx(0.06),
        pytest.approx(0.06),
    ]


def test_coverage_table_known_answers() -> None:
    t = coverage_table(ROWS, METHODS)
    assert _get(t, "low", 3, "verify-min", "coverage") == pytest.approx(0.75)
    assert _get(t, "low", 3, "naive", "coverage") == pytest.approx(0.5)
    assert _get(t, "kill", 3, "naive", "coverage") is None
    assert _get(t, "kill", 3, "vah", "coverage") == pytest.approx(0.5)
    assert _get(t, "low", 12, "vah", "coverage") == pytest.approx(1.0)  # the failed run is left out
    md = "\n".join(coverage_markdown(t, METHODS, 12))
    assert (
        "| Scenario | Naive | Verify-Min | VAH |" in md
        and "| Low | 75.0% [50.0%, 100%] (n=2) | — | 100% (n=1) |" in md
    )
    from vah.report.build import _pct

    assert _pct(0.998) == "99.8%" and _pct(1.0) == "100%" and _pct(0.9996) == "100.0%"


def test_summary_table_known_answers() -> None:
    t = summary_table(ROWS, METHODS)
    r = next(x for x in t if (x["category"], x["N"], x["method"]) == ("low", 3, "verify-min"))
    assert r["runs"] == 2
    assert r["soc_mean"] == pytest.approx(105.0) and r["soc_std"] == pytest.approx(math.sqrt(50))
    assert r["makespan_mean"] == pytest.approx(42.0) and r["makespan_std"] == pytest.approx(
        math.sqrt(8)
    )
    assert r["soc_tv_mean"] == pytest.approx(110.0)
    k = next(x for x in t if (x["category"], x["N"], x["method"]) == ("kill", 3, "naive"))
    assert k["runs"] == 0 and k["soc_mean"] is None and k["soc_std"] is None
    one = next(x for x in t if (x["category"], x["N"], x["method"]) == ("high", 3, "vah"))
    assert one["runs"] == 1 and one["soc_std"] is None  # a sample std needs two runs
    assert (
        csv_text(t, SUMMARY_COLUMNS)
        .splitlines()[0]
        .startswith(
            "category,N,method,runs,soc_mean,soc_std,makespan_mean,makespan_std,soc_tv_mean,soc_n,soc_ci_low,soc_ci_high,"
        )
    )
    for k in ("makespan", "T_M", "T_V", "excess"):
        assert {f"{k}_mean", f"{k}_n", f"{k}_ci_low", f"{k}_ci_high"} <= set(SUMMARY_COLUMNS)


def test_ccr_markdown_is_laid_out_like_the_paper() -> None:
    md = ccr_markdown(ccr_table(ROWS, METHODS), METHODS)
    assert md[0] == "| Scenario | N | n | Verify-Min | VAH |"
    assert md[2] == "| Low | 3 | 2 | -1.00 [-1.25, -0.50] | 0.90 [0.85, 1.00] |"
    assert md[3] == "|  | 12 | 0/2 | — | — |"  # the category is written once per block


def _store(tmp: Path) -> Path:
    reps: dict[tuple, RepResult] = {}
    for r in ROWS:
        key = (r["robots"], r["category"], r["rep"])
        op = {"llm_calls": 1, "llm_attempts": 2, "tokens": 50} if key == (3, "low", 0) else {}
        rr = reps.setdefault(
            key,
            RepResult(
                r["robots"],
                r["category"],
                r["rep"],
                "ok",
                1000 + r["rep"],
                0,
                None,
                3,
                2,
                {"Naive Replan would be infeasible": 1},
                None,
                0.1,
                operator_stats=op,
            ),
        )
        m = {k: r[k] for k in ("soc", "soc_tv", "makespan", "coverage", "excess")}
        rr.runs.append(
            {
                "method": r["method"],
                "status": r["status"],
                "error": "boom" if r["status"] == "failed" else None,
                "wall": 0.01,
                "metrics": {**m, "llm_calls": 2} if r["method"] == "vah" else m,
                "T_M": None,
                "T_V": None,
                "llm_calls": 2 if r["method"] == "vah" else None,
                "llm_attempts": None,
                "llm_invalid_answers": None,
                "llm_fallbacks": None,
                "tokens": None,
                "latency": None,
                **m,
            }
        )
    with ResultsStore(tmp) as st:
        st.set_meta(
            "identity", json.dumps({"methods": METHODS, "robots": [3, 12], "reps": 2, "seed": 0})
        )
        for rr in reps.values():
            assert st.add(rr, "test")
            assert not st.add(rr, "test")  # a stored repetition is never added twice
    return tmp


def test_write_report_from_a_store(tmp_path: Path) -> None:
    d = _store(tmp_path / "r")
    files = write_report(d)
    for name in (
        "ccr.csv",
        "coverage.csv",
        "summary.csv",
        "report.md",
        "figures/soc_makespan.png",
        "figures/soc_makespan.pdf",
        "figures/mixed_soc_tm_tv.png",
        "figures/mixed_soc_tm_tv.pdf",
    ):
        assert name in files and files[name].stat().st_size > 0, name
    assert (d / "ccr.csv").read_text() == csv_text(ccr_table(ROWS, METHODS), CCR_COLUMNS)
    md = (d / "report.md").read_text()
    assert "## Coverage at N = 12" in md
    assert "1 failed run(s)" in md and "1 infeasible run(s)" in md and "boom" in md
    # redraws summed per condition (low, 3: two reps)
    assert "Naive Replan would be infeasible: 2" in md
    assert "| VAH | 14 |" in md  # LLM calls summed: 7 stored vah runs with a counter of 2 each
    assert "| Operator (successful injections) | 1 | 2 | — | — | 50 | — |" in md
    assert "figures/snapshot.png" not in md  # no repetition with a t_H to re-run


def test_tiny_sweep_has_sane_intervals_and_a_runs_table(tmp_path: Path) -> None:
    import csv

    from vah.experiments import ExperimentConfig, run_sweep

    cfg = ExperimentConfig(
        robots=(3,),
        categories=("low",),
        methods=("nominal", "naive", "vah"),
        reps=3,
        workers=1,
        progress=False,
    )
    run_sweep(cfg, tmp_path)
    write_report(tmp_path, figures_too=False)

    def read(name: str) -> list[dict]:
        with open(tmp_path / name, newline="") as f:
            return list(csv.DictReader(f))

    for name, key in (("ccr.csv", "ccr"), ("coverage.csv", "coverage")):
        rows = read(name)
        assert rows and {"ci_low", "ci_high", "n"} <= set(rows[0])
        for r in rows:
            if r[key] and r["ci_low"]:
                assert float(r["ci_low"]) - 1e-9 <= float(r[key]) <= float(r["ci_high"]) + 1e-9, r
                assert int(r["n"]) == 3
    runs = read("runs.csv")
    assert len(runs) == 9 and {r["method"] for r in runs} == {"nominal", "naive", "vah"}
    assert set(runs[0]) >= {
        "seed",
        "t_H",
        "status",
        "soc",
        "makespan",
        "coverage",
        "T_M",
        "T_V",
        "excess",
        "redraws",
    }
    for r in read("summary.csv"):
        for k in ("soc", "makespan", "T_M", "excess"):
            assert (
                float(r[f"{k}_ci_low"]) - 1e-9
                <= float(r[f"{k}_mean"])
                <= float(r[f"{k}_ci_high"]) + 1e-9
            )
    md = (tmp_path / "report.md").read_text()
    assert "Wilcoxon signed-rank" in md and "| Low | 3 | VAH | 3 |" in md


def test_figures_embed_truetype_at_ieee_sizes(tmp_path: Path) -> None:
    """Every figure at both IEEE widths (``name`` 3.5 in, ``name-wide`` 7.16 in, from the PDF's
    MediaBox);
    pdffonts lists no Type 3 font; PNG and PDF are one drawing."""
    import re
    import shutil
    import subprocess

    from PIL import Image

    from vah.experiments import ExperimentConfig, run_sweep
    from vah.report.figures import WIDTHS

    assert WIDTHS == {"": 3.5, "-wide": 7.16}
    cfg = ExperimentConfig(
        robots=(3,),
        categories=("mixed", "kill"),
        methods=("nominal", "naive", "verify-min", "vah"),
        reps=2,
        workers=1,
        progress=False,
    )
    run_sweep(cfg, tmp_path)
    files = write_report(tmp_path)
    fdir = tmp_path / "figures"
    seen = set()
    for name in ("soc_makespan", "mixed_soc_tm_tv", "snapshot"):
        for suffix, want in WIDTHS.items():
            stem = f"{name}{suffix}"
            assert f"figures/{stem}.pdf" in files and f"figures/{stem}.png" in files, stem
            pdf = (fdir / f"{stem}.pdf").read_bytes()
            box = re.search(rb"/MediaBox \[ *0 0 ([0-9.]+) ([0-9.]+) *\]", pdf)
            assert box, stem
            width, height = float(box.group(1)) / 72, float(box.group(2)) / 72
            assert width == pytest.approx(want, abs=0.01), stem
            assert b"/Subtype /Type3" not in pdf and b"/FontType 3" not in pdf, stem
            assert b"/FontFile2" in pdf, stem  # an embedded TrueType program
            if shutil.which("pdffonts"):
                out = subprocess.run(
                    ["pdffonts", str(fdir / f"{stem}.pdf")], capture_output=True, text=True
                ).stdout
                body = out.splitlines()[2:]
                assert body and all("Type 3" not in line for line in body), out
                assert all("TrueType" in line and " yes " in line for line in body), out  # embedded
            w, h = Image.open(fdir / f"{stem}.png").size
            # the PNG is the same figure (same size) at 300 dpi
            assert abs(w / 300 - width) < 0.02 and abs(h / 300 - height) < 0.02, stem
            seen.add(stem)
    assert len(seen) == 6
    md = (tmp_path / "report.md").read_text()
    assert "`figures/soc_makespan.png`" in md and "`figures/soc_makespan-wide.png`" in md
    from vah.report.figures import PAPER_RC

    assert PAPER_RC["pdf.fonttype"] == 42 and PAPER_RC["font.size"] >= 7


def _texts_fit(fig, skip_axes=()) -> list[str]:
    """Problems of ``fig``'s text: under MIN_TEXT_PT, or drawn outside the figure (measured with
    Agg)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.text import Text

    from vah.report.figures import MIN_TEXT_PT, paper_style

    canvas = FigureCanvasAgg(fig)
    with paper_style():
        canvas.draw()
    renderer = canvas.get_renderer()
    bad = [
        f"{t.get_text()!r}: {t.get_fontsize()} pt"
        for t in fig.findobj(Text)
        if t.get_visible()
        and t.get_text().strip()
        and t.axes not in skip_axes
        and t.get_fontsize() < MIN_TEXT_PT - 1e-9
    ]
    # what is drawn (the tight box leaves out ticks beyond the axis limits) lies inside the page
    box, page = fig.get_tightbbox(renderer), fig.bbox_inches
    if box.x0 < -0.01 or box.y0 < -0.01 or box.x1 > page.x1 + 0.01 or box.y1 > page.y1 + 0.01:
        bad.append(
            f"drawn box {box.bounds} reaches outside the {page.width} x {page.height} in figure"
        )
    return bad


@pytest.mark.parametrize("width", [3.5, 7.16])
def test_figure_text_is_readable_at_both_widths(width: float) -> None:
    from vah import api
    from vah.report import figures

    summ = summary_table(ROWS, METHODS)
    assert _texts_fit(figures.soc_makespan_figure(summ, METHODS, width)) == []
    assert _texts_fit(figures.mixed_soc_tm_tv_figure(summ, METHODS, width)) == []
    trace = api.run(api.RunConfig(robots=6, seed=1, category="mixed", method="vah")).trace
    fig = figures.snapshot_figure(trace, int(trace["t_H"]), width)
    assert fig.get_figwidth() == pytest.approx(width)
    # glyphs inside grid cells scale with the cell; everything else (title, legend) must read
    assert _texts_fit(fig, skip_axes=fig.axes[:1]) == []


def test_infeasible_is_written_on_the_figure() -> None:
    from vah.report import figures

    summ = summary_table(ROWS, METHODS)
    fig_text: list[str] = []
    orig = figures._save

    def grab(fig, base):
        fig_text.extend(t.get_text() for ax in fig.axes for t in ax.texts)
        fig_text.append(fig._suptitle.get_text() if fig._suptitle else "")
        return []

    figures._save = grab
    try:
        figures.soc_makespan(summ, METHODS, Path("unused"))
    finally:
        figures._save = orig
    assert "infeasible" in fig_text  # Naive under Kill: no plan at t_H
    assert any("95 % bootstrap CI" in t and "n = " in t for t in fig_text)


def test_report_names_built_in_extra_methods_apart_from_plug_ins() -> None:
    from vah.report.build import _plugins_md

    out = " ".join(_plugins_md({"plugins": []}, [*METHODS, "oracle", "my-own"]))
    assert "Built-in methods beyond the paper's six: `oracle`." in out
    assert "(plug-ins): `my-own`." in out and "`oracle`, " not in out


def test_a_damaged_stored_allocation_is_one_line(tmp_path: Path) -> None:
    from vah.errors import ExperimentError
    from vah.report.build import allocation_records

    with ResultsStore(tmp_path / "s") as st:
        st.set_meta("allocation:3", "{not json")
        with pytest.raises(ExperimentError, match="stored allocation for N = 3"):
            allocation_records(st, {"allocator": "llm", "robots": [3]})


@pytest.mark.parametrize("method", ["vah", "naive"])
def test_snapshot_rerun_stops_after_t_h_and_draws_the_full_runs_frame(method):
    """The report's snapshot re-runs one repetition only one step past t_H (a sweep at
    1000 robots re-ran a whole VAH run for one frame): the frame at t_H it draws is the
    one of the whole run."""
    from vah.report.build import _snapshot_trace
    from vah.runner import RunConfig, run

    cfg = RunConfig(robots=12, seed=3, category="mixed", method=method)
    full = run(cfg).trace
    identity = {"allocator": "exact"}
    row = {"status": "ok", "seed": 3, "t_H": full["t_H"], "category": "mixed"}
    row |= {"robots": 12, "rep": 0, "true_fraction": 0.0, "claims": 1, "claim_every": 10}
    snap = _snapshot_trace(identity, [row], [method])
    assert snap is not None and snap["method"] == method
    t = full["t_H"]
    assert len(snap["steps"]) <= t + 2 < len(full["steps"])
    assert snap["steps"][t] == full["steps"][t]
