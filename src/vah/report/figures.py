"""The paper's figures with matplotlib (Agg, no pyplot state), each drawn once per width
and saved as PNG and PDF from the same Figure.

Made for a paper: TrueType (Type 42) fonts embedded in the PDFs (IEEE PDF eXpress
rejects Type 3), every figure in both IEEE widths -- ``<name>.png`` / ``<name>.pdf``
one column (3.5 in), ``<name>-wide.png`` / ``<name>-wide.pdf`` two columns (7.16 in),
see `WIDTHS` -- with 6-8 pt text at that size (the layout changes with the width, not
only the scale), units on the axes, a legend for every colour and glyph, and error
bars that say what they are.

- ``soc_makespan``: SOC and makespan bars per scenario and team size (paper, Fig.
  "Sum of costs and Makespan"); one row per category at one column, a 2 x categories
  grid at two; error bars the 95 % bootstrap interval of the mean
  (`vah.report.stats`); "infeasible" where a method has no finished run because it
  cannot plan at t_H (Naive Replan under Kill).
- ``mixed_soc_tm_tv``: SOC at T_M and at max(T_M, T_V) under Mixed, with the same
  error bars (the paper's figure has none).
- ``snapshot``: the warehouse at t_H (paper, simulation figure) drawn by
  `vah.viz.render.draw_frame`, with its legend, from a trace re-run from one stored
  repetition's seed. The glyphs inside grid cells (robot ids, role letters) scale with
  the cell, so at one column (0.07 in per cell on the 48 x 28 warehouse) they are
  small; titles and the legend keep 6.5-8 pt at both widths.
"""

from __future__ import annotations

import functools
import textwrap
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")  # no display, ever (set before anything draws)

from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from vah.report.tables import conditions, display, row_setting  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType  # the rc keys matplotlib knows (a Literal)

Row = dict[str, Any]
#: IEEE column widths in inches.
COLUMN_IN, DOUBLE_IN = 3.5, 7.16
#: file-name suffix -> width: every figure is written at both (``<name>`` and ``<name>-wide``).
WIDTHS: dict[str, float] = {"": COLUMN_IN, "-wide": DOUBLE_IN}
#: the smallest text drawn outside the grid cells of a snapshot, in points
MIN_TEXT_PT = 6.0
#: metadata left out so that the same data gives the same files
_META_PDF = {"CreationDate": None, "Creator": None, "Producer": None}
_META_PNG = {"Software": None}
#: Type 42 (TrueType) fonts in PDF/PS, and sizes that read at the printed width.
PAPER_RC: dict[RcKeyType, Any] = {
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "font.family": "DejaVu Sans",
    "mathtext.fontset": "dejavusans",
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 7,
    "figure.titlesize": 8,
    "axes.linewidth": 0.6,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "svg.fonttype": "none",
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


def _both_widths(make: Callable[[float], Figure], base: Path) -> list[Path]:
    """``make(width)`` at every width of `WIDTHS`, each Figure saved as PNG and PDF."""
    out: list[Path] = []
    for suffix, width in WIDTHS.items():
        out += _save(make(width), base.with_name(base.name + suffix))
    return out


def _wrap(text: str, width_in: float, pt: float) -> str:
    """``text`` in lines that fit ``width_in`` at ``pt`` (DejaVu Sans averages about 0.6 em a
    character)."""
    return textwrap.fill(text, width=max(20, int(width_in * 72 / (0.6 * pt))))


def _narrow(width_in: float) -> bool:
    return width_in < (COLUMN_IN + DOUBLE_IN) / 2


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
    """`soc_makespan_figure` at both widths: ``base`` (.png, .pdf) and ``base-wide``."""
    return _both_widths(lambda w: soc_makespan_figure(summary, methods, w), base)


def soc_makespan_figure(
    summary: Sequence[Row], methods: Sequence[str], width_in: float = DOUBLE_IN
) -> Figure:
    """SOC and makespan, one panel each per category; grouped bars by N, one bar per method.

    Two columns: 2 rows (SOC, makespan) x one column per category. One column: one
    row per category, SOC left and makespan right, so each panel keeps its width.
    """
    conds = conditions(summary)
    cats = list(dict.fromkeys(c for c, _ in conds))
    ns = sorted({n for _, n in conds})
    idx = {(r["category"], r["N"], r["method"]): r for r in summary}
    narrow = _narrow(width_in)
    ncat = max(len(cats), 1)
    with paper_style():
        height = 0.3 + 1.55 * ncat + 0.9 if narrow else 4.2
        fig = Figure(figsize=(width_in, height), layout="constrained")
        grid = (
            fig.subplots(ncat, 2, squeeze=False) if narrow else fig.subplots(2, ncat, squeeze=False)
        )
        width = 0.8 / max(len(methods), 1)
        col = _colors(len(methods))
        for j, cat in enumerate(cats):
            for i, (key, label) in enumerate(
                (("soc", "SOC [moves]"), ("makespan", "Makespan [steps]"))
            ):
                ax = grid[j][i] if narrow else grid[i][j]
                top = max(
                    [
                        (
                            idx[(cat, n, m)].get(f"{key}_ci_high")
                            or idx[(cat, n, m)].get(f"{key}_mean")
                            or 0
                        )
                        for n in ns
                        for m in methods
                        if (cat, n, m) in idx
                    ]
                    or [1]
                )
                for k, m in enumerate(methods):
                    xs, ys, lo, hi = [], [], [], []
                    for x, n in enumerate(ns):
                        r = idx.get((cat, n, m))
                        xk = x - 0.4 + width * (k + 0.5)
                        if r is None:
                            continue
                        if r[f"{key}_mean"] is None:
                            word = "infeasible" if r.get("infeasible") else "no finished run"
                            ax.text(
                                xk,
                                top * 0.03,
                                word,
                                rotation=90,
                                ha="center",
                                va="bottom",
                                fontsize=MIN_TEXT_PT,
                                color=col[k],
                            )
                            continue
                        xs.append(xk)
                        ys.append(r[f"{key}_mean"])
                        a, b = _yerr(r, key)
                        lo.append(a)
                        hi.append(b)
                    ax.bar(
                        xs,
                        ys,
                        width,
                        yerr=[lo, hi] if xs else None,
                        capsize=1.5,
                        color=col[k],
                        label=display(m),
                        error_kw={"elinewidth": 0.6, "capthick": 0.6},
                    )
                ax.set_xticks(range(len(ns)), [str(n) for n in ns])
                if narrow:
                    ax.set_title(f"{cat.capitalize()}: {label.split(' [')[0]}")
                    ax.set_ylabel(label if i == 0 else label.replace("Makespan", "makespan"))
                    ax.set_xlabel("team size N [robots]" if j == ncat - 1 else "")
                else:
                    ax.set_title(cat.capitalize() if i == 0 else "")
                    ax.set_xlabel("team size N [robots]" if i == 1 else "")
                    if j == 0:
                        ax.set_ylabel(label)
                ax.grid(axis="y", alpha=0.3, linewidth=0.5)
        handles = [Patch(facecolor=col[k], label=display(m)) for k, m in enumerate(methods)]
        ncols = min(len(methods), 3 if narrow else 6) or 1
        fig.legend(handles=handles, loc="outside lower center", ncols=ncols, frameon=False)
        fig.suptitle(
            _wrap(
                f"Bars: mean over finished runs; {ERRBAR_NOTE}; {_n_text(summary)}; costs from t_H",
                width_in,
                PAPER_RC["figure.titlesize"],
            )
        )
    return fig


def mixed_soc_tm_tv(
    summary: Sequence[Row], methods: Sequence[str], base: Path, category: str = "mixed"
) -> list[Path]:
    """`mixed_soc_tm_tv_figure` at both widths: ``base`` (.png, .pdf) and ``base-wide``."""
    return _both_widths(lambda w: mixed_soc_tm_tv_figure(summary, methods, w, category), base)


def mixed_soc_tm_tv_figure(
    summary: Sequence[Row],
    methods: Sequence[str],
    width_in: float = COLUMN_IN,
    category: str = "mixed",
) -> Figure:
    """Per N, per verifying method: SOC at T_M (solid) and at max(T_M, T_V) (hatched), with 95 %
    CIs.

    Nominal and Naive never verify (their SOC(T_V) is their SOC), so they are left out
    as in the paper, unless nothing else was run.
    """
    shown = [m for m in methods if m not in ("nominal", "naive")] or list(methods)
    rows = [r for r in summary if r["category"] == category]
    ns = sorted({r["N"] for r in rows})
    idx = {(r["N"], r["method"]): r for r in rows}
    with paper_style():
        narrow = _narrow(width_in)
        fig = Figure(figsize=(width_in, 2.9 if narrow else 3.0), layout="constrained")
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
                ax.bar(
                    xs,
                    ys,
                    width,
                    color=c,
                    hatch=hatch,
                    edgecolor="black",
                    linewidth=0.3,
                    yerr=[lo, hi] if xs else None,
                    capsize=1.2,
                    error_kw={"elinewidth": 0.5, "capthick": 0.5},
                )
        ax.set_xticks(range(len(ns)), [str(n) for n in ns])
        ax.set_xlabel("team size N [robots]")
        ax.set_ylabel("SOC [moves from t_H]")
        note = f"{ERRBAR_NOTE.replace(' over repetitions', '')}; {_n_text(rows)}"
        ax.set_title(
            f"SOC at T_M and at max(T_M, T_V), {category.capitalize()}\n"
            + _wrap(note, width_in, 6.5),
            fontsize=6.5,
        )
        ax.grid(axis="y", alpha=0.3, linewidth=0.5)
        if ns:
            handles = [
                Patch(facecolor=col[list(methods).index(m)], label=display(m)) for m in shown
            ]
            handles += [
                Patch(facecolor="white", edgecolor="black", label="SOC(T_M)"),
                Patch(facecolor="white", edgecolor="black", hatch="////", label="SOC(T_V)"),
            ]
            fig.legend(
                handles=handles,
                loc="outside lower center",
                ncols=3 if narrow else min(len(handles), 6),
                frameon=False,
                fontsize=6.5,
            )
        else:
            ax.text(
                0.5, 0.5, f"no {category} runs", ha="center", va="center", transform=ax.transAxes
            )
    return fig


def snapshot_figure(trace: dict, t: int, width_in: float = DOUBLE_IN) -> Figure:
    """The warehouse at step t (`vah.viz.render.draw_frame`) above the legend of every glyph.

    The legend takes as many columns (up to 4, one per 2.5 in; 2 at one column) as fit
    the width, at 6.5 pt or else 6 pt: a layout is drawn and measured, and a legend wider
    than the figure is tried smaller, then with one column fewer.
    """
    most = max(1, min(4, int(width_in / 2.5), 2 if _narrow(width_in) else 4))
    tries = [(k, pt) for k in range(most, 0, -1) for pt in (6.5, MIN_TEXT_PT)]
    for ncols, pt in tries:
        fig = _snapshot_layout(trace, t, width_in, ncols, pt)
        if (ncols, pt) == tries[-1] or _legend_fits(fig):
            return fig
    raise AssertionError("unreachable: the last layout is always returned")


def _legend_fits(fig: Figure) -> bool:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    with paper_style():
        canvas.draw()
    box = fig.legends[0].get_window_extent(canvas.get_renderer())
    return box.x0 >= fig.bbox.x0 and box.x1 <= fig.bbox.x1


def _snapshot_layout(
    trace: dict, t: int, width_in: float, ncols: int, legend_pt: float = 6.5
) -> Figure:
    from vah.viz.render import draw_frame, draw_legend, legend_handles

    w, h = trace["width"], trace["height"]
    map_h = width_in * h / w
    rows = -(-len(legend_handles(trace)) // ncols)
    leg_h = 0.16 * legend_pt / 6.5 * rows + 0.1
    title = (
        f"{trace.get('method', '')}: {trace.get('category', '')} claim at t_H = "
        f"{trace.get('t_H')}, t = {t}, N = {len(trace['robots'])}, |X| = "
        f"{len(trace.get('claim') or [])}"
    )
    title = _wrap(title, width_in, PAPER_RC["figure.titlesize"])
    head = 0.25 + 0.13 * title.count("\n")
    total = map_h + leg_h + head
    with paper_style():
        fig = Figure(figsize=(width_in, total))
        ax = fig.add_axes((0, leg_h / total, 1, map_h / total))
        draw_frame(ax, trace, min(t, len(trace["steps"]) - 1), title=False)
        fig.suptitle(title, y=1 - 0.06 / total, va="top")
        draw_legend(fig, trace, leg_h / total, fontsize=legend_pt, ncols=ncols)
    return fig


def draw_snapshot(
    trace: dict,
    t: int,
    base: Path,
    formats: Sequence[str] = ("png", "pdf"),
    width_in: float = DOUBLE_IN,
) -> list[Path]:
    """`snapshot_figure` at one width, one Figure saved in every format."""
    fig = snapshot_figure(trace, t, width_in)
    out = []
    with paper_style():
        for fmt in formats:
            p = base.with_suffix(f".{fmt}")
            fig.savefig(
                p,
                dpi=300 if fmt == "png" else None,
                metadata=_META_PNG if fmt == "png" else _META_PDF,
            )
            out.append(p)
    return out


def snapshot(trace: dict, base: Path) -> tuple[list[Path], str]:
    """PNG and PDF at both widths (``base``, ``base-wide``): one drawing per width, two files
    each."""
    t = int(trace.get("t_H") or 0)
    out: list[Path] = []
    for suffix, width in WIDTHS.items():
        out += draw_snapshot(trace, t, base.with_name(base.name + suffix), width_in=width)
    return out, "vah.report.figures.draw_snapshot (vah.viz.render.draw_frame)"


__all__ = [
    "COLUMN_IN",
    "DOUBLE_IN",
    "MIN_TEXT_PT",
    "PAPER_RC",
    "WIDTHS",
    "draw_snapshot",
    "mixed_soc_tm_tv",
    "mixed_soc_tm_tv_figure",
    "paper_style",
    "snapshot",
    "snapshot_figure",
    "soc_makespan",
    "soc_makespan_figure",
]


#: What each figure of a sweep's axes shows (the report's figure list).
AXIS_FIGURE_NOTES: dict[str, str] = {
    "true_fraction": "D_m over Oracle, makespan, coverage and robots that stood next to a real "
    "obstacle against p (one claim), mean over every condition's finished runs, "
    "95 % bootstrap CI",
    "claims": "D_m, makespan, coverage and robots next to a real obstacle against the number of "
    "claims K (at the lowest p run with every K), mean over every condition's finished "
    "runs, 95 % bootstrap CI",
    "attack": "worst-case D_m over Nominal per method and claim size k at the largest N attacked "
    "(bars), beside the mean D_m of the sweep's random claims at that N (dots)",
}
#: The panels of an axis figure: (run key, axis label).
AXIS_PANELS: tuple[tuple[str, str], ...] = (
    ("excess", "D_m [moves]"),
    ("makespan", "makespan [steps]"),
    ("coverage", "coverage [fraction of X]"),
    ("near_real", "robots next to real [robots]"),
)


def _axis_value(r: Row, key: str) -> float | None:
    if r.get("status") != "ok":
        return None
    v = r.get(key) if key in r and r.get(key) is not None else (r.get("metrics") or {}).get(key)
    if key == "near_real" and v is None and not float(r.get("true_fraction") or 0.0):
        v = 0  # no real cell: no robot next to one
    return None if v is None else float(v)


def _mean_ci(vals: Sequence[float], seed: int) -> tuple[float, float, float]:
    """Mean and 95 % percentile-bootstrap interval of the mean (B = 2000, seeded)."""
    import numpy as np

    a = np.asarray(vals, dtype=float)
    if len(a) < 2:
        return float(a.mean()), float(a.mean()), float(a.mean())
    idx = np.random.default_rng(seed).integers(0, len(a), size=(2000, len(a)))
    means = a[idx].mean(axis=1)
    return float(a.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def axis_series(
    runs: Sequence[Row], methods: Sequence[str], axis: str
) -> dict[str, dict[str, list]]:
    """Per method and panel key: [(axis value, mean, lo, hi, n)] over the runs of every condition.

    ``axis`` ``true_fraction``: runs with one claim; ``claims``: runs at the lowest p that was run
    with every K (T pooled). Empty when the axis has fewer than two values there."""
    if axis == "true_fraction":
        pool = [r for r in runs if row_setting(r)[1] == 1]
        value = lambda r: row_setting(r)[0]  # noqa: E731
    else:
        ks = {row_setting(r)[1] for r in runs}
        ps = sorted(
            p
            for p in {row_setting(r)[0] for r in runs}
            if {row_setting(r)[1] for r in runs if row_setting(r)[0] == p} == ks
        )
        pool = [r for r in runs if ps and row_setting(r)[0] == ps[0]]
        value = lambda r: row_setting(r)[1]  # noqa: E731
    xs = sorted({value(r) for r in pool})
    if len(xs) < 2:
        return {}
    out: dict[str, dict[str, list]] = {}
    for j, m in enumerate(methods):
        mine = [r for r in pool if r["method"] == m]
        out[m] = {}
        for i, (key, _) in enumerate(AXIS_PANELS):
            pts = []
            for x in xs:
                vals = [v for r in mine if value(r) == x and (v := _axis_value(r, key)) is not None]
                if vals:
                    pts.append((x, *_mean_ci(vals, 1000 * j + 10 * i + xs.index(x)), len(vals)))
            out[m][key] = pts
    return out


def axis_figures(runs: Sequence[Row], methods: Sequence[str], fdir: Path) -> dict[str, list[Path]]:
    """The figures of a sweep's axes (``true_fraction.png``, ``claims.png`` at both widths), each
    drawn when its axis has at least two values."""
    out: dict[str, list[Path]] = {}
    for axis in ("true_fraction", "claims"):
        series = axis_series(runs, methods, axis)
        if series:
            out[axis] = _both_widths(
                functools.partial(_axis_at, series, methods, axis), fdir / axis
            )
    return out


def _axis_at(
    series: dict[str, dict[str, list]], methods: Sequence[str], axis: str, width_in: float
) -> Figure:
    return axis_figure(series, methods, axis, width_in)


def axis_figure(
    series: dict[str, dict[str, list]],
    methods: Sequence[str],
    axis: str,
    width_in: float = DOUBLE_IN,
) -> Figure:
    """Four panels (D_m, makespan, coverage, robots next to a real obstacle) against the axis, one
    line per method, error bars the 95 % bootstrap interval of the mean over the runs."""
    narrow = _narrow(width_in)
    shown = [m for m in methods if m in series]
    col = _colors(len(methods))
    xlabel = "p (real fraction)" if axis == "true_fraction" else "K (claims per run)"
    with paper_style():
        fig = Figure(figsize=(width_in, 4.6 if narrow else 2.6), layout="constrained")
        grid = fig.subplots(2, 2, squeeze=False) if narrow else fig.subplots(1, 4, squeeze=False)
        axes = [a for row in grid for a in row]
        for ax, (key, label) in zip(axes, AXIS_PANELS, strict=True):
            for m in shown:
                pts = series[m][key]
                if not pts:
                    continue
                k = list(methods).index(m)
                xs = [p[0] for p in pts]
                ys = [p[1] for p in pts]
                err = [[p[1] - p[2] for p in pts], [p[3] - p[1] for p in pts]]
                ax.errorbar(
                    xs,
                    ys,
                    yerr=err,
                    color=col[k],
                    marker="o",
                    markersize=2.5,
                    linewidth=0.9,
                    capsize=1.5,
                    elinewidth=0.6,
                    label=display(m),
                )
            ax.set_title(label.split(" [")[0])
            ax.set_ylabel(label)
            ax.set_xlabel(xlabel)
            xs_all = sorted({p[0] for m in shown for p in series[m][key]})
            ax.set_xticks(xs_all, [f"{x:g}" for x in xs_all])
            ax.grid(alpha=0.3, linewidth=0.5)
        handles = [Patch(facecolor=col[list(methods).index(m)], label=display(m)) for m in shown]
        fig.legend(
            handles=handles,
            loc="outside lower center",
            ncols=min(len(shown), 4 if narrow else 7) or 1,
            frameon=False,
        )
        ns = sorted({p[4] for m in shown for ps in series[m].values() for p in ps})
        n_txt = (
            "n = 0"
            if not ns
            else f"n = {ns[0]} runs per point"
            if ns[0] == ns[-1]
            else f"n = {ns[0]}-{ns[-1]} runs per point"
        )
        what = (
            "p = fraction of claimed cells that are real; D_m over Oracle where p > 0, over "
            "Nominal at p = 0"
            if axis == "true_fraction"
            else "K claims per run; D_m over Oracle where p > 0"
        )
        errs = ERRBAR_NOTE.replace("over repetitions", "over runs")
        fig.suptitle(
            _wrap(
                f"Mean over every condition's finished runs ({what}); {errs}; {n_txt}",
                width_in,
                PAPER_RC["figure.titlesize"],
            )
        )
    return fig


def attack_figure(rows: Sequence[Row], methods: Sequence[str], base: Path) -> list[Path]:
    """Worst-case D_m per method and k at the largest N attacked (`attack_table` rows)."""
    if not rows:
        return []
    return _both_widths(lambda w: attack_bars(rows, methods, w), base)


def attack_bars(rows: Sequence[Row], methods: Sequence[str], width_in: float = COLUMN_IN) -> Figure:
    n = max(int(r["robots"]) for r in rows)
    mine = [r for r in rows if int(r["robots"]) == n]
    ks = sorted({int(r["cells"]) for r in mine})
    shown = [m for m in methods if any(r["method"] == m for r in mine)]
    idx = {(r["method"], int(r["cells"])): r for r in mine}
    col = _colors(len(ks))
    with paper_style():
        fig = Figure(figsize=(width_in, 2.6 if _narrow(width_in) else 2.4), layout="constrained")
        ax = fig.subplots()
        w = 0.8 / max(len(ks), 1)
        for j, k in enumerate(ks):
            xs = [i - 0.4 + w * (j + 0.5) for i in range(len(shown))]
            ys = [(idx.get((m, k)) or {}).get("worst_excess") or 0 for m in shown]
            ax.bar(xs, ys, w, color=col[j], label=f"worst case, k = {k}")
            for x, m in zip(xs, shown, strict=True):
                r = idx.get((m, k))
                if r is not None and r.get("worst_status") not in (None, "ok"):
                    ax.text(
                        x,
                        0,
                        r["worst_status"],
                        rotation=90,
                        ha="center",
                        va="bottom",
                        fontsize=MIN_TEXT_PT,
                    )
        means = [
            next(
                (
                    r["mean_excess"]
                    for r in mine
                    if r["method"] == m and r.get("mean_excess") is not None
                ),
                None,
            )
            for m in shown
        ]
        ax.plot(
            [i for i, v in enumerate(means) if v is not None],
            [v for v in means if v is not None],
            "k_",
            markersize=9,
            markeredgewidth=1.2,
            linestyle="none",
            label="mean D_m, random claims",
        )
        ax.set_xticks(
            range(len(shown)),
            [display(m) for m in shown],
            rotation=30 if _narrow(width_in) else 0,
            ha="right" if _narrow(width_in) else "center",
        )
        top = max(
            [float(r.get("worst_excess") or 0) for r in mine]
            + [float(v) for v in means if v is not None]
            + [1]
        )
        ax.set_ylim(0, top * 1.3)  # room for the legend above the bars
        ax.set_ylabel("D_m over Nominal [moves]")
        ax.set_title(f"Worst-case claims at N = {n} (every claimed cell false)")
        ax.grid(axis="y", alpha=0.3, linewidth=0.5)
        ax.legend(frameon=False, ncols=2 if _narrow(width_in) else 4, loc="upper left")
    return fig
