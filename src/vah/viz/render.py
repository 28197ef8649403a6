"""Snapshot figures of one trace step, like the paper's simulation figure (fig:sim).

Everything here reads only the trace (docs/trace-format.md). Cells are ``[x, y]``
with ``(0, 0)`` the upper-left corner, so the y axis points down.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless everywhere: no display, no GUI toolkit

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.artist import Artist  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.collections import Collection, LineCollection, PatchCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from vah.errors import ConfigError, TraceError  # noqa: E402
from vah.files import atomic_path, check_target, limit
from vah.verification.roles import Role

# A qualitative palette wide enough for the paper's N = 12 (tab20's dark half first
# so neighbouring ids differ strongly); larger fleets cycle.
ROBOT_COLORS: tuple[str, ...] = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#393b79",
    "#637939",
    "#8c6d31",
    "#843c39",
    "#7b4173",
    "#3182bd",
    "#e6550d",
    "#31a354",
    "#756bb1",
    "#636363",
)
WALL_COLOR = "#3a3a3a"
SHELF_COLOR = "#8d8d8d"
FREE_COLOR = "#ffffff"
PICKUP_COLOR = "#f2c14e"
CLAIM_COLOR = "#d62728"
CLAIM_FILL = "#f7b6b6"
REAL_COLOR = "#4a2511"  # a claimed cell that is a real obstacle (partly true claims)
REAL_EDGE = "#ff7f0e"
# One label per role, never shared: Verify-Min/All's "Resume" is not Rest's "R".
ROLE_ABBREV: dict[str, str] = {
    Role.VERIFY: "V",
    Role.ADAPT: "A",
    Role.HOLD: "H",
    Role.REST: "R",
    Role.STOP: "S",
    Role.WAIT: "W",
    Role.IDLE: "I",
    Role.RESUME: "Rs",
}
ROLE_COLORS: dict[str, str] = {
    Role.VERIFY: "#d62728",
    Role.ADAPT: "#ff7f0e",
    Role.HOLD: "#1f77b4",
    Role.REST: "#7f7f7f",
    Role.STOP: "#000000",
    Role.WAIT: "#bcbd22",
    Role.IDLE: "#c7c7c7",
    Role.RESUME: "#2ca02c",
}
#: What each role means, for legends (paper, Methodology; Verify-Min/All's Resume).
ROLE_MEANING: dict[str, str] = {
    Role.VERIFY: "Verify: to a stand-off, looks",
    Role.ADAPT: "Adapt: avoids unresolved cells",
    Role.HOLD: "Hold: keeps its trusted plan",
    Role.REST: "Rest: idle, not sent to look",
    Role.STOP: "Stop: cannot finish, parks",
    Role.WAIT: "Wait: waits for the verifiers",
    Role.IDLE: "Idle: delivered",
    Role.RESUME: "Resume: goes on after verification",
}
CARRY_COLOR = PICKUP_COLOR


def robot_color(i: int) -> str:
    """The colour of robot ``i`` (its drop-off shares it)."""
    return ROBOT_COLORS[i % len(ROBOT_COLORS)]


def carry_letter(robot: dict) -> str:
    """The letter a carrying robot shows: its station's resource (S0 -> A, S1 -> B, ...)."""
    return chr(ord("A") + int(robot.get("station", 0)) % 26)


def _cell(value: Any, where: str) -> tuple[int, int]:
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        raise TraceError(f"trace field {where}: expected a cell [x, y], got {value!r}")
    return int(value[0]), int(value[1])


def _cells(values: Any, where: str) -> list[tuple[int, int]]:
    if not isinstance(values, list):
        raise TraceError(
            f"trace field {where}: expected a list of cells, got {type(values).__name__}"
        )
    return [_cell(v, f"{where}[{k}]") for k, v in enumerate(values)]


def check_drawable(trace: Any, name: str = "trace") -> None:
    """Raise `TraceError` (naming ``name`` and the field) unless ``trace`` has what drawing
    needs."""
    try:
        if not isinstance(trace, dict):
            raise TraceError(f"expected a JSON object, got {type(trace).__name__}")
        for key in ("width", "height"):
            v = trace.get(key)
            if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
                raise TraceError(f"field '{key}' must be a positive int, got {v!r}")
        for key in ("blocked", "pickups", "dropoffs", "claim", "real"):
            _cells(trace.get(key) or [], key)
        inj = trace.get("injections") or []
        if not isinstance(inj, list):
            raise TraceError("field 'injections' must be a list")
        for k, i in enumerate(inj):
            if (
                not isinstance(i, dict)
                or not isinstance(i.get("t"), int)
                or isinstance(i.get("t"), bool)
            ):
                raise TraceError(f"field 'injections[{k}]' must be an object with an int 't'")
            _cells(i.get("cells") or [], f"injections[{k}].cells")
            _cells(i.get("real") or [], f"injections[{k}].real")
        robots = trace.get("robots")
        if not isinstance(robots, list) or not robots:
            raise TraceError("field 'robots' must be a non-empty list")
        for i, r in enumerate(robots):
            if not isinstance(r, dict):
                raise TraceError(f"field 'robots[{i}]' must be an object")
            _cell(r.get("dropoff"), f"robots[{i}].dropoff")
        steps = trace.get("steps")
        if not isinstance(steps, list) or not steps:
            raise TraceError("field 'steps' must be a non-empty list")
        n = len(robots)
        for k, s in enumerate(steps):
            if not isinstance(s, dict):
                raise TraceError(f"field 'steps[{k}]' must be an object")
            pos = _cells(s.get("positions"), f"steps[{k}].positions")
            if len(pos) != n:
                raise TraceError(
                    f"field 'steps[{k}].positions' has {len(pos)} entries for {n} robots"
                )
            for key in ("carrying", "delivered", "roles", "standoffs"):
                v = s.get(key)
                if v is not None and (not isinstance(v, list) or len(v) != n):
                    raise TraceError(f"field 'steps[{k}].{key}' must be null or a list of {n}")
            _cells(s.get("unresolved") or [], f"steps[{k}].unresolved")
            plans = s.get("plans")
            if plans is not None and not isinstance(plans, dict):
                raise TraceError(f"field 'steps[{k}].plans' must be an object")
            for rid, path in (plans or {}).items():
                if not (isinstance(rid, str) and rid.isascii() and rid.isdigit() and int(rid) < n):
                    raise TraceError(
                        f"field 'steps[{k}].plans' has key {rid!r}, not a robot id 0..{n - 1}"
                    )
                _cells(path, f"steps[{k}].plans[{rid}]")
            events = s.get("events") or []
            if not isinstance(events, list) or not all(
                isinstance(e, dict) and isinstance(e.get("type"), str) for e in events
            ):
                raise TraceError(
                    f"field 'steps[{k}].events' must be a list of objects with a 'type'"
                )
        calls = trace.get("verifier_calls")
        if calls is not None and (
            not isinstance(calls, list) or not all(isinstance(c, dict) for c in calls)
        ):
            raise TraceError("field 'verifier_calls' must be null or a list of objects")
        t_h = trace.get("t_H")
        if t_h is not None and (not isinstance(t_h, int) or isinstance(t_h, bool) or t_h < 0):
            raise TraceError(f"field 't_H' must be null or a non-negative int, got {t_h!r}")
        rho = trace.get("rho", 0)
        if not isinstance(rho, int) or isinstance(rho, bool) or rho < 0:
            raise TraceError(f"field 'rho' must be a non-negative int, got {rho!r}")
    except TraceError as err:
        raise TraceError(f"{name}: {err}") from None


def check_image_size(trace: dict, cell_px: int, header_px: int = 24) -> None:
    """`ConfigError` unless ``cell_px`` is 1..256 and the image stays within
    VAH_MAX_IMAGE_PIXELS."""
    if not isinstance(cell_px, int) or isinstance(cell_px, bool) or not 1 <= cell_px <= 256:
        raise ConfigError(f"--cell-px {cell_px!r}: expected 1 .. 256 pixels per cell")
    w, h = trace["width"] * cell_px, trace["height"] * cell_px + header_px
    cap = limit("image_pixels")
    if w * h > cap:
        raise ConfigError(
            f"--cell-px {cell_px}: a {w} x {h} image has {w * h:,} pixels, over the limit of "
            f"{cap:,} (use a smaller --cell-px, or raise VAH_MAX_IMAGE_PIXELS)"
        )


def check_step(trace: dict, t: int) -> int:
    """``t`` as an index into the steps, or `ConfigError` naming the valid range."""
    n = len(trace["steps"])
    if not isinstance(t, int) or not 0 <= t < n:
        raise ConfigError(f"step --at {t!r} is outside the trace's steps 0..{n - 1}")
    return t


def plans_at(trace: dict, t: int) -> dict[int, list[list[int]]]:
    """Each robot's current planned path from step ``t`` on.

    Steps record ``plans`` only when a plan changes, so the current plan is the
    latest entry at or before ``t``; it starts at the step it was recorded, hence
    the suffix from ``t - t0``.
    """
    latest: dict[int, tuple[int, list]] = {}
    for k in range(t + 1):
        for rid, path in (trace["steps"][k].get("plans") or {}).items():
            latest[int(rid)] = (k, path)
    out: dict[int, list[list[int]]] = {}
    for rid, (t0, path) in latest.items():
        rest = path[t - t0 :]
        out[rid] = rest if rest else path[-1:]
    return out


def claimed_by(trace: dict, t: int) -> list[tuple[int, int]]:
    """Every cell claimed at or before step ``t``: the claim at t_H and, with repeated
    claims, every later one made by then (the trace's ``injections``)."""
    inj = trace.get("injections") or []
    if len(inj) <= 1:
        t_h = trace.get("t_H")
        return [tuple(c) for c in trace.get("claim") or []] if t_h is not None and t >= t_h else []
    return [tuple(c) for i in inj if i["t"] <= t for c in i["cells"]]


def real_by(trace: dict, t: int) -> list[tuple[int, int]]:
    """The real obstacles among the claimed cells at step ``t`` (partly true claims)."""
    inj = trace.get("injections") or []
    if len(inj) <= 1:
        t_h = trace.get("t_H")
        return [tuple(c) for c in trace.get("real") or []] if t_h is not None and t >= t_h else []
    return [tuple(c) for i in inj if i["t"] <= t for c in i.get("real") or []]


def has_real(trace: dict) -> bool:
    return bool(trace.get("real")) or any(i.get("real") for i in trace.get("injections") or [])


def claim_state(trace: dict, t: int) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """(unresolved, resolved) claimed cells at step ``t``.

    A claimed cell is resolved once the claim exists (t >= t_H) and it is no longer
    in X_t; before t_H nothing is claimed yet, so nothing is drawn.
    """
    t_h = trace.get("t_H")
    claim = claimed_by(trace, t)
    if t_h is None or t < t_h or not claim:
        return [], []
    left = {tuple(c) for c in trace["steps"][t].get("unresolved") or []}
    unresolved = [c for c in claim if c in left]
    resolved = [c for c in claim if c not in left]
    return unresolved, resolved


def counters_at(trace: dict, t: int) -> dict[str, Any]:
    """Live counters at step ``t``: SOC so far (moves since t_H), coverage and |X_t|."""
    steps = trace["steps"]
    t_h = trace.get("t_H")
    t0 = 0 if t_h is None else t_h
    soc = 0
    for k in range(t0 + 1, t + 1):
        soc += sum(
            a != b for a, b in zip(steps[k - 1]["positions"], steps[k]["positions"], strict=False)
        )
    claim = claimed_by(trace, t)
    unresolved = len(steps[t].get("unresolved") or [])
    coverage = None
    if claim and t_h is not None and t >= t_h:
        coverage = (len(claim) - unresolved) / len(claim)
    return {"soc": soc, "coverage": coverage, "unresolved": unresolved}


def _grid_image(trace: dict) -> np.ndarray:
    """RGB image of free cells, walls (blocked border cells) and shelves (other blocked cells)."""
    w, h = trace["width"], trace["height"]
    img = np.ones((h, w, 3))
    wall = np.array(matplotlib.colors.to_rgb(WALL_COLOR))
    shelf = np.array(matplotlib.colors.to_rgb(SHELF_COLOR))
    for x, y in trace.get("blocked") or []:
        if 0 <= x < w and 0 <= y < h:
            border = x in (0, w - 1) or y in (0, h - 1)
            img[y, x] = wall if border else shelf
    return img


def draw_frame(
    ax: Axes,
    trace: dict,
    t: int,
    *,
    paths: bool = True,
    sensing: bool = True,
    roles: bool = True,
    title: bool = True,
) -> None:
    """Draw the warehouse at step ``t`` of ``trace`` on ``ax``.

    Layers, bottom to top: grid (walls dark, shelves grey), drop-offs (each robot's
    in its colour), pickup stations S0.., claimed cells (red crosses, resolved ones
    faded), sensing squares (Chebyshev radius rho), planned paths, stand-offs,
    robots (a letter when carrying), roles.
    """
    t = check_step(trace, t)
    draw_static(ax, trace)
    draw_dynamic(ax, trace, t, paths=paths, sensing=sensing, roles=roles, title=title)


def draw_static(ax: Axes, trace: dict) -> list[Artist]:
    """The layers that never change: grid, drop-offs, pickup stations; returns the artists."""
    w, h = trace["width"], trace["height"]
    robots = trace["robots"]
    out: list[Artist] = [
        ax.imshow(
            _grid_image(trace),
            interpolation="nearest",
            extent=(-0.5, w - 0.5, h - 0.5, -0.5),
            zorder=0,
        )
    ]
    # Limits after imshow, which autoscales; y grows downward like the trace's cells.
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    own = {tuple(r["dropoff"]): i for i, r in enumerate(robots)}
    others = [
        Rectangle((x - 0.45, y - 0.45), 0.9, 0.9)
        for x, y in trace.get("dropoffs") or []
        if (x, y) not in own
    ]
    if others:
        out.append(
            _add(
                ax,
                PatchCollection(
                    others, facecolor="none", edgecolor="#b0b0b0", linewidth=0.6, zorder=1
                ),
            )
        )
    if own:
        mine = [Rectangle((x - 0.45, y - 0.45), 0.9, 0.9) for x, y in own]
        out.append(
            _add(
                ax,
                PatchCollection(
                    mine,
                    facecolor=[robot_color(i) for i in own.values()],
                    edgecolor="none",
                    alpha=0.45,
                    zorder=1,
                ),
            )
        )
    pickups = trace.get("pickups") or []
    if pickups:
        out.append(
            _add(
                ax,
                PatchCollection(
                    [Rectangle((x - 0.5, y - 0.5), 1, 1) for x, y in pickups],
                    facecolor=PICKUP_COLOR,
                    edgecolor="#8a6d1d",
                    linewidth=0.8,
                    zorder=2,
                ),
            )
        )
    for k, (x, y) in enumerate(pickups):
        out.append(
            ax.text(
                x,
                y - 0.75,
                f"S{k}",
                ha="center",
                va="bottom",
                fontsize=7,
                fontweight="bold",
                zorder=9,
            )
        )
    return out


def _add(ax: Axes, coll: Collection) -> Collection:
    # autolim=False: the limits are fixed, and updating them per patch is the slow part.
    ax.add_collection(coll, autolim=False)
    return coll


def _cross_segments(
    cells: list[tuple[int, int]], r: float = 0.35
) -> list[tuple[tuple[float, float], ...]]:
    return [
        seg
        for x, y in cells
        for seg in (((x - r, y - r), (x + r, y + r)), ((x - r, y + r), (x + r, y - r)))
    ]


def draw_dynamic(
    ax: Axes,
    trace: dict,
    t: int,
    *,
    paths: bool = True,
    sensing: bool = True,
    roles: bool = True,
    title: bool = True,
) -> list[Artist]:
    """The layers of step ``t``: claim, sensing, plans, stand-offs, robots, roles; returns the
    artists."""
    step = trace["steps"][t]
    robots = trace["robots"]
    n = len(robots)
    out: list[Artist] = []
    unresolved, resolved = claim_state(trace, t)
    for cells, alpha in ((unresolved, 1.0), (resolved, 0.22)):
        if cells:
            out.append(
                _add(
                    ax,
                    PatchCollection(
                        [Rectangle((x - 0.5, y - 0.5), 1, 1) for x, y in cells],
                        facecolor=CLAIM_FILL,
                        edgecolor="none",
                        alpha=alpha,
                        zorder=3,
                    ),
                )
            )
            out.append(
                _add(
                    ax,
                    LineCollection(
                        _cross_segments(cells),
                        colors=CLAIM_COLOR,
                        linewidths=1.6,
                        alpha=alpha,
                        zorder=3,
                    ),
                )
            )
    real = real_by(trace, t)
    if real:  # a real obstacle: a dark square over its claim cross, whether observed or not
        out.append(
            _add(
                ax,
                PatchCollection(
                    [Rectangle((x - 0.4, y - 0.4), 0.8, 0.8) for x, y in real],
                    facecolor=REAL_COLOR,
                    edgecolor=REAL_EDGE,
                    linewidths=1.0,
                    zorder=3.5,
                ),
            )
        )

    pos = step["positions"]
    delivered = step.get("delivered") or [False] * n
    carrying = step.get("carrying") or [False] * n
    rho = int(trace.get("rho") or 0)
    if sensing and rho > 0:
        # Idle robots still sense, but their squares only clutter the drop-off row.
        live = [i for i in range(n) if not delivered[i]]
        if live:
            squares = [
                Rectangle((pos[i][0] - rho - 0.5, pos[i][1] - rho - 0.5), 2 * rho + 1, 2 * rho + 1)
                for i in live
            ]
            out.append(
                _add(
                    ax,
                    PatchCollection(
                        squares,
                        facecolor="none",
                        edgecolor=[robot_color(i) for i in live],
                        linewidth=0.6,
                        linestyle="--",
                        alpha=0.6,
                        zorder=4,
                    ),
                )
            )
    if paths:
        lines, colors = [], []
        for i, path in sorted(plans_at(trace, t).items()):
            if 0 <= i < n and len(path) > 1 and not delivered[i]:
                lines.append([tuple(c) for c in path])
                colors.append(robot_color(i))
        if lines:
            out.append(
                _add(
                    ax,
                    LineCollection(
                        lines,
                        colors=colors,
                        linewidths=1.2,
                        alpha=0.75,
                        zorder=5,
                        capstyle="round",
                        joinstyle="round",
                    ),
                )
            )
    standoffs = step.get("standoffs")
    if standoffs:
        for i, s in enumerate(standoffs):
            if s is not None:
                out += ax.plot(
                    [s[0]],
                    [s[1]],
                    marker="D",
                    ms=5,
                    mfc="none",
                    mec=robot_color(i),
                    mew=1.2,
                    zorder=6,
                )

    role_list = step.get("roles") if roles else None
    role_of = [role_list[i] if role_list else None for i in range(n)]
    out.append(
        _add(
            ax,
            PatchCollection(
                [Circle((x, y), 0.42) for x, y in pos],
                facecolor=[robot_color(i) for i in range(n)],
                edgecolor=[ROLE_COLORS.get(r, "black") if r else "black" for r in role_of],
                linewidth=[1.4 if r else 0.6 for r in role_of],
                zorder=7,
            ),
        )
    )
    cell_pt = _cell_points(ax, trace)
    carried = [
        (x - 0.3, y + 0.3) for i, (x, y) in enumerate(pos) if carrying[i] and not delivered[i]
    ]
    if carried:  # a gold dot: carrying its resource (letters are kept for ids and roles)
        out.append(
            _add(
                ax,
                PatchCollection(
                    [Circle(c, 0.17) for c in carried],
                    facecolor=CARRY_COLOR,
                    edgecolor="black",
                    linewidth=0.4,
                    zorder=8,
                ),
            )
        )
    for i, (x, y) in enumerate(pos):
        out.append(
            ax.text(
                x,
                y,
                str(i),
                ha="center",
                va="center",
                color="white",
                fontsize=max(3.0, 0.42 * cell_pt * (1 if i < 10 else 0.8)),
                fontweight="bold",
                zorder=8,
            )
        )
        role = role_of[i]
        if role:
            out.append(
                ax.text(
                    x + 0.45,
                    y - 0.45,
                    ROLE_ABBREV.get(role, role[:1]),
                    ha="left",
                    va="bottom",
                    color=ROLE_COLORS.get(role, "black"),
                    fontsize=max(4.0, 0.55 * cell_pt),
                    fontweight="bold",
                    zorder=9,
                )
            )

    if title:
        c = counters_at(trace, t)
        cov = "-" if c["coverage"] is None else f"{c['coverage']:.2f}"
        t_h = trace.get("t_H")
        ax.set_title(
            f"{trace.get('method', '?')}  t = {t}  (t_H = {'-' if t_h is None else t_h})   "
            f"SOC {c['soc']}  coverage {cov}  unresolved {c['unresolved']}",
            fontsize=8,
        )
    return out


def _cell_points(ax: Axes, trace: dict) -> float:
    """How many points one grid cell spans on ``ax`` (text is sized from it, so it scales)."""
    fig = ax.figure
    w_in = ax.get_position().width * fig.get_figwidth()  # type: ignore[union-attr]  # axes of a Figure, never a SubFigure
    return max(1.0, w_in * 72 / max(trace["width"], 1))


def roles_in(trace: dict) -> list[str]:
    """Every role that occurs in the trace, in ROLE_ABBREV's order (then any others)."""
    seen: set[str] = set()
    for s in trace["steps"]:
        seen.update(r for r in (s.get("roles") or []) if r)
    return [r for r in ROLE_ABBREV if r in seen] + sorted(seen - set(ROLE_ABBREV))


def legend_handles(trace: dict) -> list[Artist]:
    """One legend entry per glyph and colour the drawings of ``trace`` use."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    c0 = robot_color(0)
    rho = int(trace.get("rho") or 0)
    out: list[Artist] = [
        Patch(facecolor=WALL_COLOR, label="wall"),
        Patch(facecolor=SHELF_COLOR, label="shelf (blocked)"),
        Patch(facecolor=PICKUP_COLOR, edgecolor="#8a6d1d", label="pickup station S0, S1, ..."),
        Patch(facecolor=c0, alpha=0.45, label="drop-off (its robot's colour)"),
        Patch(facecolor="none", edgecolor="#b0b0b0", label="drop-off of no robot"),
        Line2D(
            [],
            [],
            marker="o",
            ms=7,
            mfc=c0,
            mec="black",
            ls="",
            label="robot i (id inside; ring = role)",
        ),
        Line2D(
            [],
            [],
            marker="o",
            ms=4,
            mfc=CARRY_COLOR,
            mec="black",
            mew=0.4,
            ls="",
            label="carrying its resource",
        ),
        Line2D([], [], color=c0, lw=1.2, label="planned path"),
    ]
    if rho > 0:
        out.append(
            Patch(
                facecolor="none",
                edgecolor=c0,
                linestyle="--",
                label=f"sensing square (rho = {rho})",
            )
        )
    if trace.get("claim"):
        out += [
            Line2D(
                [],
                [],
                marker="X",
                ms=7,
                mfc=CLAIM_COLOR,
                mec=CLAIM_FILL,
                ls="",
                label="claimed cell, unresolved",
            ),
            Line2D(
                [],
                [],
                marker="X",
                ms=7,
                mfc=CLAIM_COLOR,
                mec=CLAIM_FILL,
                alpha=0.25,
                ls="",
                label="claimed cell, observed",
            ),
        ]
    if has_real(trace):
        out.append(
            Patch(
                facecolor=REAL_COLOR,
                edgecolor=REAL_EDGE,
                label="claimed cell that is a real obstacle",
            )
        )
    if any(
        s.get("standoffs") and any(x is not None for x in s["standoffs"]) for s in trace["steps"]
    ):
        out.append(
            Line2D([], [], marker="D", ms=5, mfc="none", mec=c0, mew=1.2, ls="", label="stand-off")
        )
    for r in roles_in(trace):
        ab = ROLE_ABBREV.get(r, r[:1])
        out.append(
            Line2D(
                [],
                [],
                marker=f"${ab}$",
                ms=7 if len(ab) == 1 else 9,
                color=ROLE_COLORS.get(r, "black"),
                ls="",
                label=f"{ab} = {ROLE_MEANING.get(r, r)}",
            )
        )
    return out


def draw_legend(
    fig: Figure, trace: dict, top: float, fontsize: float = 6.0, ncols: int | None = None
) -> None:
    """The legend in the figure band below ``top`` (figure fraction)."""
    handles = legend_handles(trace)
    width_in = fig.get_figwidth()
    cols = ncols or max(1, min(4, int(width_in / 2.5)))
    fig.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, top),
        ncols=cols,
        fontsize=fontsize,
        frameon=False,
        handlelength=1.4,
        columnspacing=1.0,
        borderaxespad=0.2,
    )


def legend_rows(trace: dict, width_px: int, dpi: int = 100) -> int:
    return -(-len(legend_handles(trace)) // max(1, min(4, int(width_px / dpi / 2.5))))


def frame_figure(
    trace: dict, cell_px: int = 16, header_px: int = 24, dpi: int = 100, legend_px: int = 0
) -> tuple[Figure, Axes]:
    """A figure whose axes map each cell to exactly ``cell_px`` pixels, under a title band and
    above a legend band of ``legend_px`` pixels (0: none)."""
    w, h = trace["width"], trace["height"]
    width_px, height_px = w * cell_px, h * cell_px + header_px + legend_px
    fig = plt.figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    ax = fig.add_axes((0, legend_px / height_px, 1, h * cell_px / height_px))
    ax.set_axis_off()
    if legend_px:
        draw_legend(fig, trace, legend_px / height_px, fontsize=7.0)
    return fig, ax


def legend_band_px(trace: dict, cell_px: int, dpi: int = 100) -> int:
    """Pixels the legend band needs under a ``cell_px`` frame (rows of 7 pt text)."""
    return 14 * legend_rows(trace, trace["width"] * cell_px, dpi) + 8


def header_title(fig: Figure, ax: Axes, header_px: int) -> None:
    """Move the axes title into the figure's header band, shrunk to fit its width."""
    text = ax.get_title()
    ax.set_title("")
    if not text or header_px <= 0:
        return
    # About 0.6 em per character: points that make the line fit the image's width.
    fit = fig.bbox.width * 72 / (fig.dpi * 0.6 * len(text))
    size = max(4.0, min(8.0, fit, header_px * 0.5))
    fig.suptitle(text, fontsize=size, y=1 - (header_px / 2) / fig.bbox.height, va="center")


def render_png(
    trace: dict,
    t: int,
    path: str | Path,
    *,
    cell_px: int = 16,
    header_px: int = 24,
    legend_px: int = 0,
    **layers: bool,
) -> Path:
    """Write step ``t`` of ``trace`` as a PNG and return its path.

    Geometry (relied on by tests): the image is ``width * cell_px`` by
    ``height * cell_px + header_px + legend_px`` pixels; cell ``(x, y)`` spans pixels
    ``[x * cell_px, (x + 1) * cell_px)`` by ``header_px + [y * cell_px, (y + 1) * cell_px)``;
    the legend (every glyph and colour) fills the ``legend_px`` band at the bottom.
    ``layers`` passes ``paths``, ``sensing``, ``roles``, ``title`` to `draw_frame`.
    """
    check_drawable(trace)
    check_step(trace, t)
    check_image_size(trace, cell_px, header_px)
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ConfigError(f"--out {path}: a render is written as .png")
    check_target(path)
    fig, ax = frame_figure(trace, cell_px, header_px, legend_px=legend_px)
    try:
        draw_frame(ax, trace, t, **layers)
        if layers.get("title", True):
            header_title(fig, ax, header_px)
        # Write beside the target and rename, so a reader never sees half a PNG.
        with atomic_path(path, ".png") as tmp:
            fig.savefig(tmp, dpi=fig.dpi)
    finally:
        plt.close(fig)
    return path
