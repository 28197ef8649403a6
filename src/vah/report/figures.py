"""The paper's figures with matplotlib (Agg, no pyplot state), each drawn once and saved as
PNG and PDF from the same Figure.

Made for a paper: TrueType (Type 42) fonts embedded in the PDFs (IEEE PDF eXpress
rejects Type 3), IEEE sizes (one column 3.5 in, two columns 7.16 in) with 7-8 pt
text at that size, units on the axes, a legend for every colour and glyph, and
error bars that say what they are.

- ``soc_makespan`` (7.16 in): SOC and makespan bars per scenario and team size
  (paper, Fig. "Sum of costs and Makespan"); error bars the 95 % bootstrap
  interval of the mean (`vah.report.stats`); "infeasible" where a method has no
  finished run because it cannot plan at t_H (Naive Replan under Kill).
- ``mixed_soc_tm_tv`` (3.5 in): SOC at T_M and at max(T_M, T_V) under Mixed, with
  the same error bars (the paper's figure has none).
- ``snapshot`` (7.16 in): the warehouse at t_H (paper, simulation figure) drawn by
  `vah.viz.render.draw_frame`, with its legend, from a trace re-run from one
  stored repetition's seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # no display, ever (set before anything draws)

from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from vah.report.tables import conditions, display  # noqa: E402

Row = dict[str, Any]
#: IEEE column widths in inches.
COLUMN_IN, DOUBLE_IN = 3.5, 7.16
#: metadata left out so that the same data gives the same files
_META_PDF = {"CreationDate": None, "Creator": None, "Producer": None}
_META_PNG = {"Software": None}
#: Type 42 (TrueType) fonts in PDF/PS, and sizes that read at the printed width.
PAPER_RC: dict[str, Any] = {
    "pdf.fonttype": 42, "ps.fonttype": 42, "font.family": "DejaVu Sans", "mathtext.fontset": "dejavusans",
    "font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "xtick.labelsize": 7, "ytick.labelsize": 7,
    "legend.fontsize": 7, "figure.titlesize": 8, "axes.linewidth": 0.6, "xtick.major.width": 0.6,
    "ytick.major.width": 0.6, "svg.fonttype": "none",
}
ERRBAR_NOTE = "error bars: 95 % bootstrap CI of the mean over repetitions"


@contextmanager
def paper_style():
    with matplotlib.rc_context(PAPER_RC):
        yield


def _save(fig: Figure, base: Path) -> list[Path]:
    out = [base.with_suffix(".png"), base.with_suffix(".pdf")]
    with paper_style():
        fig.savefig(out[0], dpi=300, metadata=_META_PNG)
        fig.savefig(out[1], metadata=_META_PDF)
    return out


def _colors(n: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def _yerr(r: Row, key: str) -> tuple[float, float]:
    """(below, above) the mean, from the row's interval; (0, 0) without one."""
    m, lo, hi = r.get(f"{key}_mean"), r.get(f"{key}_ci_low"), r.get(f"{key}_ci_high")
    if m is None or lo is None or hi is None:
        return 0.0, 0.0
    return max(0.0, m - lo), max(0.0, hi - m)


def _n_text(rows: Sequence[Row]) -> str:
    ns = sorted({int(r["runs"]) for r in rows if r.get("runs")})
    if not ns:
        return "n = 0"
    return f"n = {ns[0]} runs per bar" if len(ns) == 1 else f"n = {ns[0]}-{ns[-1]} runs per bar"


def soc_makespan(summary: Sequence[Row], methods: Sequence[str], base: Path) -> list[Path]:
    """Two rows (SOC, makespan) x one column per category; grouped bars by N, one bar per method."""
    conds = conditions(summary)
    cats = list(dict.fromkeys(c for c, _ in conds))
    ns = sorted({n for _, n in conds})
    idx = {(r["category"], r["N"], r["method"]): r for r in summary}
    with paper_style():
        fig = Figure(figsize=(DOUBLE_IN, 4.2), layout="constrained")
        axes = fig.subplots(2, max(len(cats), 1), squeeze=False)
        width = 0.8 / max(len(methods), 1)
        col = _colors(len(methods))
        for j, cat in enumerate(cats):
            for i, (key, label) in enumerate((("soc", "SOC [moves]"), ("makespan", "Makespan [steps]"))):
                ax = axes[i][j]
                top = max([(idx[(cat, n, m)].get(f"{key}_ci_high") or idx[(cat, n, m)].get(f"{key}_mean") or 0)
                           for n in ns for m in methods if (cat, n, m) in idx] or [1])
                for k, m in enumerate(methods):
                    xs, ys, lo, hi = [], [], [], []
                    for x, n in enumerate(ns):
                        r = idx.get((cat, n, m))
                        xk = x - 0.4 + width * (k + 0.5)
                        if r is None:
                            continue
                        if r[f"{key}_mean"] is None:
                            word = "infeasible" if r.get("infeasible") else "no finished run"
                            ax.text(xk, top * 0.03, word, rotation=90, ha="center", va="bottom", fontsize=5.5,
                                    color=col[k])
                            continue
                        xs.append(xk)
                        ys.append(r[f"{key}_mean"])
                        a, b = _yerr(r, key)
                        lo.append(a)
                        hi.append(b)
                    ax.bar(xs, ys, width, yerr=[lo, hi] if xs else None, capsize=1.5, color=col[k],
                           label=display(m), error_kw={"elinewidth": 0.6, "capthick": 0.6})
                ax.set_xticks(range(len(ns)), [str(n) for n in ns])
                ax.set_title(cat.capitalize() if i == 0 else "")
                ax.set_xlabel("team size N [robots]" if i == 1 else "")
                if j == 0:
                    ax.set_ylabel(label)
                ax.grid(axis="y", alpha=0.3, linewidth=0.5)
        handles = [Patch(facecolor=col[k], label=display(m)) for k, m in enumerate(methods)]
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(methods), 6), frameon=False)
        fig.suptitle(f"Bars: mean over finished runs; {ERRBAR_NOTE}; {_n_text(summary)}; costs from t_H")
        return _save(fig, base)


def mixed_soc_tm_tv(summary: Sequence[Row], methods: Sequence[str], base: Path, category: str = "mixed") -> list[Path]:
    """Per N, per verifying method: SOC at T_M (solid) and at max(T_M, T_V) (hatched), with 95 % CIs.

    Nominal and Naive never verify (their SOC(T_V) is their SOC), so they are left out
    as in the paper, unless nothing else was run.
    """
    shown = [m for m in methods if m not in ("nominal", "naive")] or list(methods)
    rows = [r for r in summary if r["category"] == category]
    ns = sorted({r["N"] for r in rows})
    idx = {(r["N"], r["method"]): r for r in rows}
    with paper_style():
        fig = Figure(figsize=(COLUMN_IN, 2.9), layout="constrained")
        ax = fig.subplots()
        col = _colors(len(methods))
        width = 0.8 / max(2 * len(shown), 1)
        for k, m in enumerate(shown):
            c = col[list(methods).index(m)]  # the same colour as in the other figure
            for h, (key, hatch) in enumerate((("soc", None), ("soc_tv", "////"))):
                xs, ys, lo, hi = [], [], [], []
                for x, n in enumerate(ns):
                    r = idx.get((n, m))
                    if r is None or r.get(f"{key}_mean") is None:
                        continue
                    xs.append(x - 0.4 + width * (2 * k + h + 0.5))
                    ys.append(r[f"{key}_mean"])
                    a, b = _yerr(r, key)
                    lo.append(a)
                    hi.append(b)
                ax.bar(xs, ys, width, color=c, hatch=hatch, edgecolor="black", linewidth=0.3,
                       yerr=[lo, hi] if xs else None, capsize=1.2, error_kw={"elinewidth": 0.5, "capthick": 0.5})
        ax.set_xticks(range(len(ns)), [str(n) for n in ns])
        ax.set_xlabel("team size N [robots]")
        ax.set_ylabel("SOC [moves from t_H]")
        ax.set_title(f"SOC at T_M and at max(T_M, T_V), {category.capitalize()}\n"
                     f"{ERRBAR_NOTE.replace(' over repetitions', '')}; {_n_text(rows)}", fontsize=6.5)
        ax.grid(axis="y", alpha=0.3, linewidth=0.5)
        if ns:
            handles = [Patch(facecolor=col[list(methods).index(m)], label=display(m)) for m in shown]
            handles += [Patch(facecolor="white", edgecolor="black", label="SOC(T_M)"),
                        Patch(facecolor="white", edgecolor="black", hatch="////", label="SOC(T_V)")]
            fig.legend(handles=handles, loc="outside lower center", ncols=3, frameon=False, fontsize=6.5)
        else:
            ax.text(0.5, 0.5, f"no {category} runs", ha="center", va="center", transform=ax.transAxes)
        return _save(fig, base)


def draw_snapshot(trace: dict, t: int, base: Path, formats: Sequence[str] = ("png", "pdf"),
                  width_in: float = DOUBLE_IN) -> list[Path]:
    """The warehouse at step t (`vah.viz.render.draw_frame`) with the legend of every glyph,
    one Figure saved in every format."""
    from vah.viz.render import draw_frame, draw_legend, legend_rows

    w, h = trace["width"], trace["height"]
    map_h = width_in * h / w
    rows = legend_rows(trace, int(width_in * 100))
    leg_h = 0.16 * rows + 0.1
    with paper_style():
        fig = Figure(figsize=(width_in, map_h + leg_h + 0.25))
        total = map_h + leg_h + 0.25
        ax = fig.add_axes((0, leg_h / total, 1, map_h / total))
        draw_frame(ax, trace, min(t, len(trace["steps"]) - 1), title=False)
        fig.suptitle(f"{trace.get('method', '')}: {trace.get('category', '')} claim at t_H = {trace.get('t_H')}, "
                     f"t = {t}, N = {len(trace['robots'])}, |X| = {len(trace.get('claim') or [])}", y=1 - 0.06 / total,
                     va="top")
        draw_legend(fig, trace, leg_h / total, fontsize=6.5)
        out = []
        for fmt in formats:
            p = base.with_suffix(f".{fmt}")
            fig.savefig(p, dpi=300 if fmt == "png" else None, metadata=_META_PNG if fmt == "png" else _META_PDF)
            out.append(p)
    return out


def snapshot(trace: dict, base: Path) -> tuple[list[Path], str]:
    """PNG and PDF: one drawing (`draw_snapshot`), two files."""
    t = int(trace.get("t_H") or 0)
    return draw_snapshot(trace, t, base), "vah.report.figures.draw_snapshot (vah.viz.render.draw_frame)"


__all__ = ["COLUMN_IN", "DOUBLE_IN", "PAPER_RC", "draw_snapshot", "mixed_soc_tm_tv", "paper_style",
           "snapshot", "soc_makespan"]
