"""The paper's figures with matplotlib (Agg, no pyplot state): PNG and PDF.

- ``soc_makespan``: SOC and makespan bars per scenario and team size, error
  bars one sample standard deviation (paper, Fig. "Sum of costs and Makespan").
- ``mixed_soc_tm_tv``: SOC at T_M and at max(T_M, T_V) under Mixed.
- ``snapshot``: the warehouse at t_H (paper, simulation figure), from a trace
  re-run from one stored repetition's seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")  # no display, ever (set before anything draws)

from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402

from vah.report.tables import conditions, display  # noqa: E402

Row = dict[str, Any]
#: metadata left out so that the same data gives the same files
_META_PDF = {"CreationDate": None, "Creator": None, "Producer": None}
_META_PNG = {"Software": None}


def _save(fig: Figure, base: Path) -> list[Path]:
    out = [base.with_suffix(".png"), base.with_suffix(".pdf")]
    fig.savefig(out[0], dpi=150, metadata=_META_PNG)
    fig.savefig(out[1], metadata=_META_PDF)
    return out


def _colors(n: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def soc_makespan(summary: Sequence[Row], methods: Sequence[str], base: Path) -> list[Path]:
    """Two rows (SOC, makespan) x one column per category; grouped bars by N, one bar per method."""
    conds = conditions(summary)
    cats = list(dict.fromkeys(c for c, _ in conds))
    ns = sorted({n for _, n in conds})
    idx = {(r["category"], r["N"], r["method"]): r for r in summary}
    fig = Figure(figsize=(3.2 * max(len(cats), 1) + 1, 5.5), layout="constrained")
    axes = fig.subplots(2, max(len(cats), 1), squeeze=False)
    width = 0.8 / max(len(methods), 1)
    col = _colors(len(methods))
    for j, cat in enumerate(cats):
        for i, (key, label) in enumerate((("soc", "SOC"), ("makespan", "Makespan"))):
            ax = axes[i][j]
            for k, m in enumerate(methods):
                xs, ys, es = [], [], []
                for x, n in enumerate(ns):
                    r = idx.get((cat, n, m))
                    if r is None or r[f"{key}_mean"] is None:
                        continue
                    xs.append(x - 0.4 + width * (k + 0.5))
                    ys.append(r[f"{key}_mean"])
                    es.append(r[f"{key}_std"] or 0.0)
                ax.bar(xs, ys, width, yerr=es, capsize=2, color=col[k], label=display(m),
                       error_kw={"elinewidth": 0.7})
            ax.set_xticks(range(len(ns)), [str(n) for n in ns])
            ax.set_title(f"{cat.capitalize()}" if i == 0 else "", fontsize=10)
            ax.set_xlabel("N" if i == 1 else "")
            if j == 0:
                ax.set_ylabel(label)
            ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=min(len(methods), 6), fontsize=8)
    return _save(fig, base)


def mixed_soc_tm_tv(summary: Sequence[Row], methods: Sequence[str], base: Path, category: str = "mixed") -> list[Path]:
    """Per N, per verifying method: SOC at T_M (solid) and at max(T_M, T_V) (hatched).

    Nominal and Naive never verify (their SOC(T_V) is their SOC), so they are left out
    as in the paper, unless nothing else was run.
    """
    shown = [m for m in methods if m not in ("nominal", "naive")] or list(methods)
    rows = [r for r in summary if r["category"] == category]
    ns = sorted({r["N"] for r in rows})
    idx = {(r["N"], r["method"]): r for r in rows}
    fig = Figure(figsize=(7, 3.6), layout="constrained")
    ax = fig.subplots()
    col = _colors(len(methods))
    width = 0.8 / max(2 * len(shown), 1)
    for k, m in enumerate(shown):
        c = col[list(methods).index(m)]  # the same colour as in the other figure
        for h, (key, hatch) in enumerate((("soc_mean", None), ("soc_tv_mean", "//"))):
            xs, ys = [], []
            for x, n in enumerate(ns):
                r = idx.get((n, m))
                if r is None or r[key] is None:
                    continue
                xs.append(x - 0.4 + width * (2 * k + h + 0.5))
                ys.append(r[key])
            ax.bar(xs, ys, width, color=c, hatch=hatch, edgecolor="black", linewidth=0.3,
                   label=display(m) if h == 0 else None)
    ax.set_xticks(range(len(ns)), [str(n) for n in ns])
    ax.set_xlabel("N")
    ax.set_ylabel("SOC")
    ax.set_title(f"SOC at T_M and T_V under {category.capitalize()}", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    if ns:
        handles, _ = ax.get_legend_handles_labels()
        handles += [Patch(facecolor="white", edgecolor="black", label="SOC(T_M)"),
                    Patch(facecolor="white", edgecolor="black", hatch="//", label="SOC(T_V)")]
        ax.legend(handles=handles, fontsize=7, ncols=2)
    else:
        ax.text(0.5, 0.5, f"no {category} runs", ha="center", va="center", transform=ax.transAxes)
    return _save(fig, base)


def draw_snapshot(trace: dict, t: int, base: Path, formats: Sequence[str] = ("png", "pdf")) -> list[Path]:
    """The warehouse at step t: shelves, stations S_k, drop-offs in their robot's colour, robots
    (a letter when carrying), claimed cells as red squares with a cross."""
    w, h = trace["width"], trace["height"]
    step = trace["steps"][min(t, len(trace["steps"]) - 1)]
    fig = Figure(figsize=(w / 5, h / 5 + 0.5), layout="constrained")
    ax = fig.subplots()
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)  # y grows downwards, as in the map file
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    img = np.ones((h, w, 3))
    for x, y in trace["blocked"]:
        img[y, x] = 0.35  # one image instead of a patch per cell: much faster to draw
    ax.imshow(img, interpolation="nearest", origin="upper", extent=(-0.5, w - 0.5, h - 0.5, -0.5))
    col = _colors(len(trace["robots"]))
    for rb in trace["robots"]:
        x, y = rb["dropoff"]
        ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, color=col[rb["id"]], alpha=0.45, lw=0))
    for k, (x, y) in enumerate(trace["pickups"]):
        ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, color="gold", lw=0))
        ax.text(x, y, f"S{k}", ha="center", va="center", fontsize=5, weight="bold")
    for x, y in trace.get("claim") or []:
        ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, color="red", alpha=0.8, lw=0))
        ax.text(x, y, "×", ha="center", va="center", fontsize=7, color="white")
    for rb, (x, y), carrying in zip(trace["robots"], step["positions"], step["carrying"], strict=False):
        ax.scatter([x], [y], s=40, color=col[rb["id"]], edgecolors="black", linewidths=0.5, zorder=3)
        label = chr(ord("A") + int(rb.get("station", 0))) if carrying else str(rb["id"])
        ax.text(x, y, label, ha="center", va="center", fontsize=4.5, color="white", zorder=4, weight="bold")
    ax.set_title(f"{trace.get('category', '')} claim at t_H = {trace.get('t_H')}, N = {len(trace['robots'])}, "
                 f"|X| = {len(trace.get('claim') or [])}", fontsize=8)
    out = []
    for fmt in formats:
        p = base.with_suffix(f".{fmt}")
        fig.savefig(p, dpi=150, metadata=_META_PNG if fmt == "png" else _META_PDF)
        out.append(p)
    return out


def snapshot(trace: dict, base: Path) -> tuple[list[Path], str]:
    """PNG by `vah.viz.render.render_png` when it is available (else drawn here), PDF drawn here."""
    t = int(trace.get("t_H") or 0)
    try:
        from vah.viz.render import render_png  # lazy: the viz module is optional for reports

        png = Path(render_png(trace, t, base.with_suffix(".png")) or base.with_suffix(".png"))
        return [png, *draw_snapshot(trace, t, base, ("pdf",))], "vah.viz.render.render_png"
    except Exception:  # ImportError, or a viz bug: a report must still be written
        return draw_snapshot(trace, t, base), "vah.report.figures.draw_snapshot"
