"""`vah report DIR`: the tables, report.md and the figures of a results directory."""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vah.errors import ExperimentError
from vah.experiments.config import setting_label
from vah.experiments.store import DB_NAME, ResultsStore
from vah.experiments.worker import LLM_COLUMNS
from vah.files import loads_json
from vah.report import figures
from vah.report.tables import (
    CCR_COLUMNS,
    COVERAGE_COLUMNS,
    RUNS_COLUMNS,
    SUMMARY_COLUMNS,
    by_setting,
    ccr_table,
    conditions,
    coverage_table,
    csv_text,
    display,
    method_order,
    row_setting,
    runs_table,
    summary_table,
)

Row = dict[str, Any]
FAILED = frozenset({"failed", "timeout", "error"})
#: The sweep axes' columns, first in every CSV of a sweep beyond the paper's setting.
AXIS_COLUMNS = ("true_fraction", "claims", "claim_every")


def _with_axes(table: Sequence[Row], s: tuple[float, int, int]) -> list[Row]:
    return [{"true_fraction": s[0], "claims": s[1], "claim_every": s[2], **row} for row in table]


def _write(path: Path, text: str) -> Path:
    from vah.files import write_text_atomic  # follows symlinks, refuses non-regular targets

    write_text_atomic(path, text)
    return path


def _f(v: float | None, digits: int = 2) -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def _pct(v: float | None) -> str:
    """A percentage with one decimal, except exactly 100 (99.8 % must not read as 100 %)."""
    if v is None:
        return "—"
    return "100%" if v == 1.0 else f"{100 * v:.1f}%"


def _ci(lo: float | None, hi: float | None, fmt=None) -> str:
    fmt = fmt or (lambda v: f"{v:.2f}")
    return "" if lo is None or hi is None else f" [{fmt(lo)}, {fmt(hi)}]"


def _md_table(
    header: Sequence[str], rows: Sequence[Sequence[str]], align: str | None = None
) -> list[str]:
    align = align or "l" + "c" * (len(header) - 1)
    sep = ["---" if a == "l" else ":---:" for a in align]
    out = ["| " + " | ".join(header) + " |", "| " + " | ".join(sep) + " |"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def ccr_markdown(ccr: Sequence[Row], methods: Sequence[str]) -> list[str]:
    """Rows category x N, columns the methods (as the paper's CCR table)."""
    cols = [m for m in methods if m not in ("naive", "nominal")] or [
        m for m in methods if m != "naive"
    ]
    idx = {(r["category"], r["N"], r["method"]): r for r in ccr}

    def cell(r: Row | None) -> str:
        if r is None:
            return "—"
        return _f(r["ccr"]) + _ci(r.get("ci_low"), r.get("ci_high"))

    rows, last = [], None
    for cat, n in conditions(ccr):
        pairs = {idx[(cat, n, m)].get("n") for m in cols if (cat, n, m) in idx}
        rows.append(
            [
                cat.capitalize() if cat != last else "",
                str(n),
                "/".join(str(k) for k in sorted(p for p in pairs if p is not None)) or "0",
                *(cell(idx.get((cat, n, m))) for m in cols),
            ]
        )
        last = cat
    return _md_table(["Scenario", "N", "n", *map(display, cols)], rows, "lll" + "c" * len(cols))


def coverage_markdown(cov: Sequence[Row], methods: Sequence[str], n: int) -> list[str]:
    """Coverage at one N: rows categories, columns methods (nominal left out, as in the paper)."""
    cols = [m for m in methods if m != "nominal"] or list(methods)
    idx = {(r["category"], r["method"]): r for r in cov if r["N"] == n}
    cats = list(dict.fromkeys(r["category"] for r in cov if r["N"] == n))

    def cell(r: Row | None) -> str:
        if r is None or r["coverage"] is None:
            return "—"
        return (
            _pct(r["coverage"])
            + _ci(r.get("ci_low"), r.get("ci_high"), _pct)
            + f" (n={r.get('n')})"
        )

    rows = [[c.capitalize(), *(cell(idx.get((c, m))) for m in cols)] for c in cats]
    return _md_table(["Scenario", *map(display, cols)], rows)


def summary_markdown(summary: Sequence[Row]) -> list[str]:
    """Mean [95 % bootstrap CI] per metric; n = finished runs (T_V: runs where X was fully
    observed)."""
    rows = []
    for r in summary:

        def mci(k: str, r: Row = r) -> str:
            return _f(r.get(f"{k}_mean"), 1) + _ci(
                r.get(f"{k}_ci_low"), r.get(f"{k}_ci_high"), lambda v: f"{v:.1f}"
            )

        tv_n = r.get("T_V_n")
        rows.append(
            [
                r["category"].capitalize(),
                str(r["N"]),
                display(r["method"]),
                str(r["runs"]),
                mci("soc"),
                mci("makespan"),
                _f(r["soc_tv_mean"], 1),
                mci("T_M"),
                mci("T_V") + ("" if tv_n is None or tv_n == r["runs"] else f" (n={tv_n})"),
                mci("excess"),
            ]
        )
    return _md_table(
        ["Scenario", "N", "Method", "n", "SOC", "Makespan", "SOC(T_V)", "T_M", "T_V", "D_m"],
        rows,
        "lllccccccc",
    )


def paired_md(runs: Sequence[Row], methods: Sequence[str], reference: str = "naive") -> list[str]:
    """Wilcoxon signed-rank of each method's D_m against Naive Replan's, paired by repetition."""
    from vah.report.stats import holm, paired_test

    if reference not in methods:
        return [f"No paired tests: {reference} was not run."]
    by: dict[tuple[str, int, str], dict[int, Row]] = defaultdict(dict)
    for r in runs:
        by[(r["category"], int(r["robots"]), r["method"])][int(r["rep"])] = r
    tests = []
    for cat, n in conditions(runs):
        ref = by.get((cat, n, reference), {})
        for m in methods:
            if m in (reference, "nominal"):
                continue
            mine = by.get((cat, n, m), {})
            reps = sorted(
                k
                for k in set(ref) & set(mine)
                if ref[k].get("excess") is not None and mine[k].get("excess") is not None
            )
            if not reps:
                tests.append((cat, n, m, {"n": 0, "median_diff": None, "stat": None, "p": None}))
                continue
            tests.append(
                (
                    cat,
                    n,
                    m,
                    paired_test(
                        [mine[k]["excess"] for k in reps], [ref[k]["excess"] for k in reps]
                    ),
                )
            )
    adj = holm([t["p"] for *_, t in tests])

    def p_text(p: float | None) -> str:
        return "—" if p is None else ("< 0.0001" if p < 1e-4 else f"{p:.4f}")

    rows = [
        [
            c.capitalize(),
            str(n),
            display(m),
            str(t["n"]),
            _f(t["median_diff"], 1),
            _f(t["stat"], 1),
            p_text(t["p"]),
            p_text(a),
        ]
        for (c, n, m, t), a in zip(tests, adj, strict=True)
    ]
    return [
        "Wilcoxon signed-rank test (two-sided, scipy; zero differences dropped) of each method's "
        f"D_m against {display(reference)}'s on the same repetitions (same t_H and claim); n = "
        "complete pairs, median of D_m(method) - D_m(naive) in moves; Holm = Holm-adjusted over "
        "the whole table. — : no pair (e.g. Naive Replan cannot finish under Kill) or no "
        "non-zero difference.",
        "",
        *_md_table(
            ["Scenario", "N", "Method", "n", "median diff", "W", "p", "p (Holm)"], rows, "lllccccc"
        ),
    ]


def _redraws_md(reps: Sequence[Row]) -> list[str]:
    per: dict[tuple[str, int], Counter] = defaultdict(Counter)
    draws: Counter = Counter()
    nrep: Counter = Counter()
    for r in reps:
        key = (r["category"], r["robots"])
        per[key].update(r["redraws"])
        draws[key] += r["draws"]
        nrep[key] += 1
    total = sum(sum(c.values()) for c in per.values())
    out = [
        f"{total} redraw(s) in total over {len(reps)} repetition(s). A redraw is a claim that was "
        "drawn again: inside one draw (e.g. Naive Replan would be infeasible) or a whole attempt "
        "with a new seed (a `ClaimError` or an operator's refusal, `OperatorError`).",
        "",
    ]
    rows = []
    for cat, n in sorted(
        per,
        key=lambda k: (
            k[0] not in ("low", "high", "mixed", "kill"),
            ("low", "high", "mixed", "kill").index(k[0])
            if k[0] in ("low", "high", "mixed", "kill")
            else 0,
            k[1],
        ),
    ):
        causes = "; ".join(f"{c}: {k}" for c, k in sorted(per[(cat, n)].items())) or "—"
        rows.append(
            [
                cat.capitalize(),
                str(n),
                str(nrep[(cat, n)]),
                str(draws[(cat, n)]),
                str(sum(per[(cat, n)].values())),
                causes,
            ]
        )
    return out + _md_table(
        ["Scenario", "N", "repetitions", "draws", "redraws", "causes"], rows, "llcccl"
    )


def _failed_md(runs: Sequence[Row], reps: Sequence[Row]) -> list[str]:
    out = []
    bad_reps = [r for r in reps if r["status"] != "ok"]
    if bad_reps:
        out.append(f"{len(bad_reps)} repetition(s) found no successful injection:")
        out += [f"- {r['category']} N={r['robots']} rep {r['rep']}: {r['error']}" for r in bad_reps]
        out.append("")
    cnt: Counter = Counter()
    for r in runs:
        if r["status"] != "ok":
            cnt[(r["category"], r["robots"], r["method"], r["status"])] += 1
    if not cnt:
        return [*out, "Every run finished."]
    n_failed = sum(v for (_, _, _, s), v in cnt.items() if s in FAILED)
    n_inf = sum(v for (_, _, _, s), v in cnt.items() if s not in FAILED)
    out.append(
        f"{n_failed} failed run(s) (failed, timeout, error) and {n_inf} infeasible run(s) "
        "(no plan at t_H: expected for Naive Replan under Kill, where sealed drop-offs are walls)."
    )
    out.append("")
    rows = [
        [c.capitalize(), str(n), display(m), s, str(v)] for (c, n, m, s), v in sorted(cnt.items())
    ]
    out += _md_table(["Scenario", "N", "Method", "status", "runs"], rows, "lllll")
    errs = Counter(r["error"] for r in runs if r["status"] in FAILED and r.get("error"))
    if errs:
        out += ["", "Errors (most frequent first):"] + [
            f"- {k} x {e[:200]}" for e, k in errs.most_common(10)
        ]
    return out


def _llm_md(runs: Sequence[Row], methods: Sequence[str], reps: Sequence[Row] = ()) -> list[str]:
    rows = []
    op: Counter = Counter()
    for r in reps:
        op.update(
            {k: v for k, v in (r.get("operator_stats") or {}).items() if isinstance(v, int | float)}
        )
    for m in methods:
        mine = [r for r in runs if r["method"] == m]
        vals = {k: [r[k] for r in mine if r.get(k) is not None] for k in LLM_COLUMNS}
        if not any(vals.values()):
            continue
        cells = []
        for k in LLM_COLUMNS:
            xs = vals[k]
            cells.append(
                "—"
                if not xs
                else (f"{sum(xs) / len(xs):.2f} s mean" if k == "latency" else f"{sum(xs):g}")
            )
        rows.append([display(m), *cells])
    if op:
        cells = [f"{op[k]:g}" if k in op else "—" for k in LLM_COLUMNS[:5]]
        lat = op.get("latency")
        n_rep = sum(1 for r in reps if r.get("operator_stats"))
        rows.append(
            [
                "Operator (successful injections)",
                *cells,
                "—" if lat is None else f"{lat / max(n_rep, 1):.2f} s mean",
            ]
        )
    if not rows:
        return ["No LLM counters: every run used the deterministic modules (no LLM calls)."]
    return [
        "Sums over all stored runs; latency is the mean per run (per injection for the operator).",
        "",
        *_md_table(
            ["Method", "calls", "attempts", "invalid answers", "fallbacks", "tokens", "latency"],
            rows,
            "lcccccc",
        ),
    ]


def _plugins_md(identity: dict, methods: Sequence[str]) -> list[str]:
    """Which plug-ins the sweep loaded, and which of its methods are not the paper's."""
    from vah.experiments.config import PAPER_METHODS

    plugins = identity.get("plugins") or []
    extra = [m for m in methods if m not in PAPER_METHODS]
    if not plugins and not extra:
        return []
    out = []
    if plugins:
        out.append(
            "Plug-ins loaded by the sweep and its workers: "
            + ", ".join(f"`{p}`" for p in plugins)
            + "."
        )
    from vah.methods import METHODS

    builtin = [m for m in extra if m in METHODS and METHODS.spec(m).origin is None]
    plug = [m for m in extra if m not in builtin]
    if builtin:
        out.append(
            "Built-in methods beyond the paper's six: " + ", ".join(f"`{m}`" for m in builtin) + "."
        )
    if plug:
        out.append(
            "Methods that are not the paper's (plug-ins): "
            + ", ".join(f"`{m}`" for m in plug)
            + "."
        )
    return [*out, ""]


def allocation_records(st: ResultsStore, identity: dict) -> dict[int, dict]:
    """The pinned allocation of each N of a non-exact allocator (empty for the exact one)."""
    if identity.get("allocator", "exact") == "exact":
        return {}
    out = {}
    for n in identity.get("robots") or []:
        raw = st.meta(f"allocation:{n}")
        if raw is not None:
            out[int(n)] = loads_json(
                raw, f"{st.path}: stored allocation for N = {n}", ExperimentError
            )
    return out


def _allocation_md(identity: dict, records: dict[int, dict]) -> list[str]:
    """The allocator's cost against the exact allocation (sum of distances d(start, pickup) +
    d(pickup, drop-off))."""
    if not records:
        return [f"Allocator `{identity.get('allocator')}`: no stored allocation."]
    rows = []
    for n, r in sorted(records.items()):
        gap = r["cost"] - r["exact_cost"]
        rel = "—" if not r["exact_cost"] else f"{100 * gap / r['exact_cost']:+.1f}%"
        rows.append(
            [
                str(n),
                r["source"],
                str(r["attempts"]),
                str(r["invalid_answers"]),
                str(r["exact_cost"]),
                str(r["cost"]),
                f"{gap:+d}",
                rel,
            ]
        )
    fb = sum(1 for r in records.values() if r["source"] == "fallback")
    return [
        f"Allocator `{identity.get('allocator')}`, asked once per N and pinned for every run; "
        f"{fb} of {len(records)} allocation(s) fell back to the exact one (a fallback's cost is "
        "the exact cost). Cost: sum over robots of d(start, pickup) + d(pickup, drop-off) on the "
        "true grid.",
        "",
        *_md_table(
            ["N", "source", "attempts", "invalid answers", "exact cost", "cost", "gap", "gap %"],
            rows,
            "lccccccc",
        ),
    ]


def _snapshot_trace(
    identity: dict,
    reps: Sequence[Row],
    methods: Sequence[str],
    records: dict[int, dict] | None = None,
) -> dict | None:
    """Re-run one repetition (Mixed at the largest N, rep 0 when present) to get a trace at
    t_H: one step past it, not the whole run (the frame drawn is the same; its legend
    then lists what the frame can show, not the glyphs of later steps)."""
    from vah.runner import RunConfig, run_methods

    ok = [r for r in reps if r["status"] == "ok" and r["seed"] is not None and r["t_H"] is not None]
    if not ok:
        return None
    ok.sort(key=lambda r: (r["category"] != "mixed", -r["robots"], r["rep"]))
    r = ok[0]
    m = "naive" if "naive" in methods else methods[0]
    pinned = (records or {}).get(int(r["robots"]))
    extra = {"allocator": identity["allocator"], "allocation": pinned} if pinned is not None else {}
    cfg = RunConfig(
        **extra,
        robots=r["robots"],
        seed=r["seed"],
        category=r["category"],
        method=m,
        layout=identity.get("layout"),
        rho=identity.get("rho", 2),
        verifier=identity.get("verifier", "deterministic"),
        operator=identity.get("operator", "compromised"),
        max_steps=1,  # the figure draws t_H: one step past it is enough
        station_seed=identity.get("station_seed", 0),
        true_fraction=row_setting(r)[0],
        claims=row_setting(r)[1],
        claim_every=row_setting(r)[2] or 10,
    )
    _, (res,) = run_methods(cfg, [m])
    return res.trace


ATTACK_COLUMNS = (
    "robots",
    "method",
    "mean_excess",
    "runs",
    "worst_excess",
    "worst_status",
    "worst_claim",
    "t_H",
    "evaluated",
    "cells",
)


def attack_table(runs: Sequence[Row], attack: dict) -> list[dict]:
    """One row per (N, k, method) attacked: the sweep's mean D_m (at the paper's setting, the
    attack's: p = 0, one claim) and the worst case found."""
    out = []
    for r in attack["rows"]:
        ex = [
            x["excess"]
            for x in runs
            if x["robots"] == r["robots"]
            and x["method"] == r["method"]
            and x["status"] == "ok"
            and x["excess"] is not None
            and row_setting(x) == (0.0, 1, 0)
        ]
        out.append(
            {
                "robots": r["robots"],
                "method": r["method"],
                "cells": r.get("cells", attack.get("cells")),
                "mean_excess": round(sum(ex) / len(ex), 2) if ex else None,
                "runs": len(ex),
                "worst_excess": r["worst_excess"],
                "worst_status": r["status"],
                "worst_claim": " ".join(f"({x},{y})" for x, y in r["claim"]),
                "t_H": r["t_H"],
                "evaluated": r["evaluated"],
            }
        )
    return out


def attack_markdown(rows: Sequence[dict]) -> list[str]:
    body = [
        [
            str(r["robots"]),
            str(r["cells"]),
            r["method"],
            _f(r["mean_excess"], 1) + f" (n = {r['runs']})",
            ("—" if r["worst_excess"] is None else str(r["worst_excess"]))
            + ("" if r["worst_status"] == "ok" else f" ({r['worst_status']})"),
            r["worst_claim"],
            str(r["evaluated"]),
        ]
        for r in rows
    ]
    return _md_table(
        ["N", "k", "method", "mean D_m", "worst-case D_m", "worst claim", "claims simulated"], body
    )


def write_report(directory: str | Path, figures_too: bool = True) -> dict[str, Path]:
    """Write ccr.csv, coverage.csv, summary.csv, report.md and the figures into ``directory``."""
    d = Path(directory)
    if not (d / DB_NAME).exists():
        raise ExperimentError(
            f"{d} holds no results ({DB_NAME} is missing); run `vah experiment --out {d}` first"
        )
    with ResultsStore(d) as st:
        runs, reps = st.runs(), st.repetitions()
        identity = st.meta_json("identity") or {}
        versions = sorted({r["code_version"] for r in reps})
        records = allocation_records(st, identity)
        attack = st.meta_json("attack")
    methods = method_order(runs, identity.get("methods"))
    run_sets, rep_sets = by_setting(runs), by_setting(reps)
    settings = sorted(set(run_sets) | set(rep_sets))
    axes = bool(settings) and settings != [(0.0, 1, 0)]  # a sweep beyond the paper's setting
    per: dict[tuple[float, int, int], tuple[list[Row], list[Row], list[Row]]] = {}
    for st_ in settings:
        rs = run_sets.get(st_, [])
        per[st_] = (ccr_table(rs, methods), coverage_table(rs, methods), summary_table(rs, methods))
    if axes:
        ccr = [row for k, v in per.items() for row in _with_axes(v[0], k)]
        cov = [row for k, v in per.items() for row in _with_axes(v[1], k)]
        summ = [row for k, v in per.items() for row in _with_axes(v[2], k)]
        runs_rows = [
            row
            for k in settings
            for row in _with_axes(runs_table(run_sets.get(k, []), rep_sets.get(k, []), methods), k)
        ]
        pre: tuple[str, ...] = AXIS_COLUMNS
    else:
        ccr, cov, summ = per[settings[0]] if settings else ([], [], [])
        runs_rows, pre = runs_table(runs, reps, methods), ()
    out = {
        "runs.csv": _write(d / "runs.csv", csv_text(runs_rows, (*pre, *RUNS_COLUMNS))),
        "ccr.csv": _write(d / "ccr.csv", csv_text(ccr, (*pre, *CCR_COLUMNS))),
        "coverage.csv": _write(d / "coverage.csv", csv_text(cov, (*pre, *COVERAGE_COLUMNS))),
        "summary.csv": _write(d / "summary.csv", csv_text(summ, (*pre, *SUMMARY_COLUMNS))),
    }
    if attack and attack.get("rows"):
        out["attack.csv"] = _write(
            d / "attack.csv", csv_text(attack_table(runs, attack), ATTACK_COLUMNS)
        )
    # the paper's figures at one setting: the paper's when it was run, else the first
    fig_set = (0.0, 1, 0) if (0.0, 1, 0) in per else (settings[0] if settings else None)
    fig_summ = per[fig_set][2] if fig_set is not None else []
    fig_notes: list[str] = []
    if figures_too:
        fdir = d / "figures"
        fdir.mkdir(exist_ok=True)
        for p in figures.soc_makespan(fig_summ, methods, fdir / "soc_makespan"):
            out[f"figures/{p.name}"] = p
        for p in figures.mixed_soc_tm_tv(fig_summ, methods, fdir / "mixed_soc_tm_tv"):
            out[f"figures/{p.name}"] = p
        if axes and fig_set is not None:
            fig_notes.append(f"SOC and makespan figures at {setting_label(fig_set)}")
        snap_reps = rep_sets.get(fig_set, []) if fig_set is not None else []
        trace = _snapshot_trace(identity, snap_reps, methods, records) if methods else None
        if trace is not None:
            paths, how = figures.snapshot(trace, fdir / "snapshot")
            for p in paths:
                out[f"figures/{p.name}"] = p
            fig_notes.append(
                f"snapshot: {trace['category']} N = {len(trace['robots'])}, seed {trace['seed']}, "
                f"t_H = {trace['t_H']}, method {trace['method']} (PNG by {how})"
            )
        for name, paths in figures.axis_figures(runs, methods, fdir).items():
            for p in paths:
                out[f"figures/{p.name}"] = p
            fig_notes.append(
                f"{name}: `figures/{name}.png`, `figures/{name}-wide.png` (`.pdf`): "
                + figures.AXIS_FIGURE_NOTES[name]
            )
        if attack and attack.get("rows"):
            paths = figures.attack_figure(attack_table(runs, attack), methods, fdir / "attack")
            for p in paths:
                out[f"figures/{p.name}"] = p
            if paths:
                fig_notes.append(
                    "attack: `figures/attack.png`, `figures/attack-wide.png` (`.pdf`): "
                    + figures.AXIS_FIGURE_NOTES["attack"]
                )

    def per_setting(make: Any) -> list[str]:
        """One table per setting under its own heading (one table at the paper's setting)."""
        if not axes:
            return list(make(*per[settings[0]], run_sets.get(settings[0], []))) if settings else []
        lines: list[str] = []
        for k, v in per.items():
            lines += [f"### {setting_label(k)}", "", *make(*v, run_sets.get(k, [])), ""]
        return lines

    ns = sorted({int(r["robots"]) for r in runs})
    n_cov = 12 if 12 in ns else (ns[-1] if ns else 12)
    lines = [
        "# vah experiment report",
        "",
        f"Results: `{d / DB_NAME}`; configuration: `config.toml`; code version(s): "
        f"{', '.join(versions) or '—'}.",
        "",
        f"Grid: N in {{{', '.join(map(str, identity.get('robots') or []))}}}, categories "
        f"{', '.join(identity.get('categories') or [])}, methods {', '.join(methods)}; M = "
        f"{identity.get('reps')} successful repetitions per condition; base seed "
        f"{identity.get('seed')}; verifier `{identity.get('verifier')}`, operator "
        f"`{identity.get('operator')}`"
        + (
            f", allocator `{identity['allocator']}`."
            if identity.get("allocator", "exact") != "exact"
            else "."
        ),
        *_plugins_md(identity, methods),
        *(
            [
                f"Sweep axes: every repetition at {len(settings)} setting(s): "
                + "; ".join(setting_label(k) for k in settings)
                + " (p: each claimed cell a real obstacle with probability p; K claims T steps "
                "apart). A repetition's seed, t_H and first claim are the same at every "
                "setting. Where p > 0, D_m (and so CCR) is measured against Oracle, not Nominal "
                "(docs/semantics.md)."
            ]
            if axes
            else []
        ),
        f"Stored: {len(reps)} repetition(s), {len(runs)} run(s).",
        "",
        "## Cascade containment ratio (CCR)",
        "",
        "CCR = 1 - sum_m D_m(pi) / sum_m D_m(naive) over the condition's repetitions; — is "
        "undefined (the denominator is 0, or Naive Replan cannot finish: Kill). [a, b]: 95 % "
        "percentile-bootstrap interval (B = 2000 resamples of the repetitions, drawn once per "
        "condition and shared by every method: paired; seeded, so the same rows give the same "
        "interval); n = repetitions paired with Naive Replan.",
        "",
        *per_setting(lambda c, v, s, r: ccr_markdown(c, methods)),
        "",
        f"## Coverage at N = {n_cov} (at max(T_M, T_V))",
        "",
        "Mean over finished runs [95 % bootstrap interval] (n = finished runs); one decimal "
        "unless exactly 100 %.",
        "",
        *per_setting(lambda c, v, s, r: coverage_markdown(v, methods, n_cov)),
        "",
        "## SOC, makespan, T_M, T_V and D_m",
        "",
        "Mean [95 % bootstrap interval of the mean] over the n finished runs (T_V: over the runs "
        "where X was fully observed, n given when fewer); SOC, SOC(T_V) and D_m in moves from "
        "t_H, makespan in steps from t_H, T_M and T_V absolute steps. Sample standard deviations "
        "are in `summary.csv`.",
        "",
        *per_setting(lambda c, v, s, r: summary_markdown(s)),
        "",
        "## Paired comparison with Naive Replan",
        "",
        *per_setting(lambda c, v, s, r: paired_md(r, methods)),
        "",
        "## Redraws",
        "",
        *_redraws_md(reps),
        "",
        "## Failed runs",
        "",
        *_failed_md(runs, reps),
        "",
        "## LLM counters",
        "",
        *_llm_md(runs, methods, reps),
        "",
    ]
    if attack and attack.get("rows"):
        ks = attack["cells"]
        lines += [
            "## Worst-case claims (`--attack`)",
            "",
            "The claim of at most k = "
            f"{', '.join(map(str, ks)) if isinstance(ks, list) else ks} "
            "cells on or near the trusted paths that maximises each "
            f"method's D_m over Nominal, found by `vah attack` with {attack['budget']} "
            "simulations (seed "
            f"{attack['seed']}, every claimed cell false), beside the method's mean D_m over this "
            "sweep's finished runs of the same N (every category; p = 0, one claim). A worst case "
            "that did not finish is marked by its status. Rules: docs/semantics.md, "
            '"Worst-case attacker".',
            "",
            *attack_markdown(attack_table(runs, attack)),
            "",
        ]
    if identity.get("allocator", "exact") != "exact":
        lines += ["## Allocation at t = 0", "", *_allocation_md(identity, records), ""]
    if figures_too:
        lines += [
            "## Figures",
            "",
            "Each figure in one-column (3.5 in, `NAME.png` / `.pdf`) and two-column (7.16 in, "
            "`NAME-wide.png` / `.pdf`) width; PNG (300 dpi) and PDF are the same drawing.",
            "",
            "- SOC and makespan per scenario and team size: `figures/soc_makespan.png`, "
            "`figures/soc_makespan-wide.png` (`.pdf`)",
            "- SOC at T_M and T_V under Mixed: `figures/mixed_soc_tm_tv.png`, "
            "`figures/mixed_soc_tm_tv-wide.png` (`.pdf`)",
            *(
                ["- Warehouse at t_H: `figures/snapshot.png`, `figures/snapshot-wide.png` (`.pdf`)"]
                if "figures/snapshot.png" in out
                else []
            ),
            *[f"- {n}" for n in fig_notes],
            "",
        ]
    out["report.md"] = _write(d / "report.md", "\n".join(lines))
    return out
