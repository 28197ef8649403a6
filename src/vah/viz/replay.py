"""A self-contained HTML replay of one or more traces (no server, no network).

The file holds the trace data as JSON inside a ``<script type="application/json">``
and a small inline script that draws it as SVG. Robots are ``<g class="robot">``
elements carrying ``data-trace``, ``data-robot``, ``data-x`` and ``data-y``, so a
test (or a curious user) can read positions back from the DOM. Two or more traces
of the same grid are shown side by side on one timeline.

The cascade (which routes a claim changes, and when each cluster is verified) is
derived here from what the trace records, nothing else: route changes from the
``plans`` (`route_changes`), cluster verifications from ``unresolved``
(`cluster_verifications`), each robot's nominal path from the t = 0 plans, and the
strip's series (`cascade_series`: excess moves, |X_t|, coverage).
The page shows robot ids, a "nominal vs actual" overlay (off by default), a magenta
ring on robots whose route changed, ``route`` and ``verified`` log entries, the strip
under each map and a legend of every glyph and role.
"""

from __future__ import annotations

import html
import json
from importlib import resources
from pathlib import Path
from typing import Any

from vah.errors import ConfigError, TraceError
from vah.trace.io import write_text_atomic
from vah.viz.render import ROBOT_COLORS, ROLE_ABBREV, ROLE_COLORS, ROLE_MEANING, check_drawable

# The page's skeleton, style and script: package data beside this module (viz/assets),
# edited as HTML, CSS and JS; read once, as UTF-8, exactly as stored.
_ASSETS = resources.files("vah.viz") / "assets"
_TEMPLATE = (_ASSETS / "replay.html").read_text(encoding="utf-8")
_CSS = (_ASSETS / "replay.css").read_text(encoding="utf-8")
_JS = (_ASSETS / "replay.js").read_text(encoding="utf-8")

# Fields of a trace the page uses; the rest (e.g. the operator's incoming message)
# stays out of the file: a replay is a view, not a copy.
_KEEP = (
    "method",
    "category",
    "seed",
    "layout",
    "width",
    "height",
    "blocked",
    "pickups",
    "dropoffs",
    "robots",
    "rho",
    "t_H",
    "T_nom",
    "claim",
    "clusters",
    "status",
    "error",
    "metrics",
    "steps",
    "verifier_calls",
    "vah_version",
    "real",
    "injections",
)
_STEP_KEEP = (
    "t",
    "positions",
    "carrying",
    "delivered",
    "unresolved",
    "roles",
    "standoffs",
    "events",
    "plans",
)
# Fields two traces must share to be replayed in step, cell for cell.
_SAME_GRID = ("width", "height", "blocked", "pickups", "dropoffs")
# Fields that may differ but make a side-by-side comparison unfair; shown as a note.
_SAME_SCENARIO = ("layout", "seed", "t_H", "claim", "category")


def _norm(value: Any) -> Any:
    """Order-insensitive form of a list of cells, so [[1,2],[0,0]] equals [[0,0],[1,2]]."""
    if isinstance(value, list) and all(isinstance(v, list) for v in value):
        return sorted(tuple(v) for v in value)
    return value


def _label(trace: dict, k: int, names: list[str] | None) -> str:
    if names is not None:
        return str(names[k])
    return f"trace {k + 1} (method {trace.get('method', '?')!r}, seed {trace.get('seed', '?')})"


def check_traces(traces: list[dict], names: list[str] | None = None) -> list[str]:
    """Check that ``traces`` can be replayed together; return notes on scenario differences.

    Raises `TraceError` naming the trace and the field when one is not drawable or
    when two do not share a grid or a fleet size.
    """
    if not isinstance(traces, list | tuple) or not traces:
        raise ConfigError("a replay needs at least one trace")
    if names is not None and len(names) != len(traces):
        raise ConfigError(f"{len(names)} names for {len(traces)} traces")
    for k, tr in enumerate(traces):
        check_drawable(tr, _label(tr, k, names))
    first, notes = traces[0], []
    for k, tr in enumerate(traces[1:], start=1):
        for key in _SAME_GRID:
            if _norm(tr.get(key)) != _norm(first.get(key)):
                raise TraceError(
                    f"{_label(tr, k, names)} and {_label(first, 0, names)} differ in field "
                    f"'{key}': a side-by-side replay needs the same grid"
                )
        if len(tr["robots"]) != len(first["robots"]):
            raise TraceError(
                f"{_label(tr, k, names)} has {len(tr['robots'])} robots, "
                f"{_label(first, 0, names)} {len(first['robots'])} (field 'robots')"
            )
        differ = [key for key in _SAME_SCENARIO if _norm(tr.get(key)) != _norm(first.get(key))]
        if differ:
            notes.append(
                f"{_label(tr, k, names)} differs from {_label(first, 0, names)} in "
                + ", ".join(differ)
                + ": not the same scenario"
            )
    return notes


def _trim(path: list) -> list:
    """A path without its trailing waits (a plan that only waits longer is the same route)."""
    out = [tuple(c) for c in path]
    while len(out) > 1 and out[-1] == out[-2]:
        out.pop()
    return out


def route_changes(trace: dict) -> list[tuple[int, list[int]]]:
    """(t, robots) for every step at which some robot's route changed, from t_H on.

    Derived from the trace's ``plans``: robot i's route changes at t when the plan recorded
    at t differs (trailing waits aside) from the rest, from t, of the plan it followed
    until then. Empty when the trace records no plans (sweeps leave them out).
    """
    t_h = trace.get("t_H")
    if t_h is None:
        return []
    current: dict[int, tuple[int, list]] = {}
    out = []
    for k, st in enumerate(trace["steps"]):
        changed = []
        for rid, path in sorted((st.get("plans") or {}).items(), key=lambda kv: int(kv[0])):
            i = int(rid)
            if k >= t_h and i in current:
                k0, old = current[i]
                rest = old[k - k0 :] or old[-1:]
                if _trim(rest) != _trim(path):
                    changed.append(i)
            current[i] = (k, path)
        if changed:
            out.append((k, changed))
    return out


def cluster_verifications(trace: dict) -> list[tuple[int, int, int, int]]:
    """(t, cluster id, I(q), |q|) at the first step from t_H on where no cell of cluster q is
    unresolved any more: the cluster is verified (fully observed), whatever the method."""
    t_h = trace.get("t_H")
    if t_h is None:
        return []
    todo = {int(q["id"]): q for q in trace.get("clusters") or []}
    out = []
    for k in range(t_h, len(trace["steps"])):
        left = {tuple(c) for c in trace["steps"][k].get("unresolved") or []}
        for qid in sorted(todo):
            q = todo[qid]
            if not any(tuple(c) in left for c in q["cells"]):
                out.append((k, qid, int(q.get("impact", 0)), len(q["cells"])))
                del todo[qid]
    return out


def nominal_paths(trace: dict) -> list[list] | None:
    """Each robot's plan at t = 0 (its nominal path), or None when the trace has no plans."""
    first = trace["steps"][0].get("plans") or {}
    n = len(trace["robots"])
    if any(str(i) not in first for i in range(n)):
        return None
    return [first[str(i)] for i in range(n)]


def cascade_series(trace: dict) -> dict[str, list]:
    """Per step: ``excess`` (moves since t_H minus the nominal paths' moves over the same steps;
    None without nominal paths), ``unresolved`` (|X_t|) and ``coverage`` (observed share of X)."""
    steps, n = trace["steps"], len(trace["robots"])
    t0 = trace.get("t_H")
    nom = nominal_paths(trace)
    from vah.viz.render import claimed_by

    def nom_at(i: int, k: int) -> tuple:
        p = nom[i]  # type: ignore[index]
        return tuple(p[min(k, len(p) - 1)])

    excess, unresolved, coverage = [], [], []
    run = 0
    for k, st in enumerate(steps):
        if t0 is not None and k > t0:
            moved = sum(
                tuple(a) != tuple(b)
                for a, b in zip(steps[k - 1]["positions"], st["positions"], strict=False)
            )
            nom_moved = (
                sum(nom_at(i, k - 1) != nom_at(i, k) for i in range(n)) if nom is not None else 0
            )
            run += moved - nom_moved
        excess.append(run if (nom is not None and t0 is not None) else None)
        u = len(st.get("unresolved") or [])
        unresolved.append(u)
        claim = len(claimed_by(trace, k))  # with repeated claims: the cells claimed by step k
        coverage.append((claim - u) / claim if (claim and t0 is not None and k >= t0) else None)
    return {"excess": excess, "unresolved": unresolved, "coverage": coverage}


def derived(trace: dict) -> dict:
    """What the page shows beyond the raw trace, computed from the trace alone."""
    routes = route_changes(trace)
    first: list[int | None] = [None] * len(trace["robots"])
    for t, rs in routes:
        for i in rs:
            if first[i] is None:
                first[i] = t
    return {
        "routes": routes,
        "verified": cluster_verifications(trace),
        "nominal": nominal_paths(trace),
        "series": cascade_series(trace),
        "changed_from": first,
    }


def _slim(trace: dict, name: str) -> dict:
    out = {k: trace.get(k) for k in _KEEP}
    out["steps"] = [{k: s.get(k) for k in _STEP_KEEP if k in s} for s in trace["steps"]]
    out["name"] = name
    op = trace.get("operator") or {}
    out["operator_template"] = op.get("template") if isinstance(op, dict) else None
    out["derived"] = derived(trace)
    return out


def replay_html(
    traces: list[dict], names: list[str] | None = None, title: str | None = None
) -> str:
    """The replay page for ``traces`` as one HTML string."""
    notes = check_traces(traces, names)
    labels = [names[k] if names else f"{tr.get('method', '?')}" for k, tr in enumerate(traces)]
    payload = {
        "traces": [_slim(tr, labels[k]) for k, tr in enumerate(traces)],
        "colors": list(ROBOT_COLORS),
        "role_colors": ROLE_COLORS,
        "role_abbrev": ROLE_ABBREV,
        "role_meaning": ROLE_MEANING,
        "notes": notes,
    }
    # '<' never appears outside JSON strings, so escaping it keeps '</script>' out of the data.
    data = json.dumps(payload, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    if title is None:
        first = traces[0]
        title = (
            f"vah replay: {' vs '.join(labels)} - {first.get('layout', '?')}, "
            f"{first.get('category', '?')}, seed {first.get('seed', '?')}"
        )
    return (
        _TEMPLATE.replace("__TITLE__", html.escape(title))
        .replace("__CSS__", _CSS)
        .replace("__JS__", _JS)
        .replace("__DATA__", data)
    )


def write_replay(traces: list[dict], path: str | Path, names: list[str] | None = None) -> Path:
    """Write one self-contained HTML replay of ``traces`` to ``path`` (atomically) and return it.

    ``names`` labels the traces in the page and in error messages (the CLI passes
    the file names).
    """
    text = replay_html(list(traces) if isinstance(traces, tuple) else traces, names)
    path = Path(path)
    write_text_atomic(path, text)
    return path
