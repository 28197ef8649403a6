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
from pathlib import Path
from typing import Any

from vah.errors import ConfigError, TraceError
from vah.trace.io import write_text_atomic
from vah.viz.render import ROBOT_COLORS, ROLE_ABBREV, ROLE_COLORS, ROLE_MEANING, check_drawable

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


_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>__TITLE__</title>
<style>__CSS__</style>
</head>
<body>
<header>
  <h1>__TITLE__</h1>
  <div id="controls">
    <button id="play" type="button" title="play / pause (space)">&#9654; play</button>
    <button id="prev" type="button" title="step back (left arrow)">&#9664;</button>
    <input id="slider" type="range" min="0" max="0" value="0" step="1" aria-label="time step">
    <button id="next" type="button" title="step forward (right arrow)">&#9654;</button>
    <span id="tlabel">t = 0</span>
    <button id="jump-th" type="button" title="jump to t_H">t_H</button>
    <label>speed <select id="speed"><option value="500">2/s</option><option value="250" selected>4/s</option>
      <option value="100">10/s</option></select></label>
    <span class="layers">
      <label><input type="checkbox" data-layer="paths" checked> paths</label>
      <label><input type="checkbox" data-layer="sense" checked> sensing</label>
      <label><input type="checkbox" data-layer="roles" checked> roles</label>
      <label><input type="checkbox" data-layer="claim" checked> claim</label>
      <label title="each robot's nominal path (t = 0 plan, dashed) and the cells it actually visited so far (solid)"><input type="checkbox" data-layer="overlay"> nominal vs actual</label>
    </span>
  </div>
  <div id="notes"></div>
</header>
<main id="panels"></main>
<footer id="legend">
  <h2>Legend</h2>
  <ul>
    <li><svg width="14" height="14"><rect width="14" height="14" fill="#3a3a3a"/></svg> wall</li>
    <li><svg width="14" height="14"><rect width="14" height="14" fill="#8d8d8d"/></svg> shelf / obstacle</li>
    <li><svg width="14" height="14"><rect width="14" height="14" fill="#f2c14e" stroke="#8a6d1d"/></svg> pickup station S<i>k</i></li>
    <li><svg width="14" height="14"><rect width="14" height="14" fill="#1f77b4" opacity="0.45"/></svg> a robot's drop-off (robot's colour)</li>
    <li><svg width="14" height="14"><circle cx="7" cy="7" r="6" fill="#1f77b4" stroke="#000"/><text x="7" y="10.5" font-size="9" text-anchor="middle" fill="#fff" font-weight="bold">3</text></svg> robot 3 (its id; ring colour = its role)</li>
    <li><svg width="14" height="14"><circle cx="7" cy="7" r="6" fill="#1f77b4"/><circle cx="3.5" cy="10.5" r="2.6" fill="#f2c14e" stroke="#000" stroke-width="0.6"/></svg> carrying its resource (gold dot)</li>
    <li><svg width="16" height="16"><circle cx="8" cy="8" r="7" fill="none" stroke="#e7298a" stroke-width="2" stroke-dasharray="3 2"/></svg> route changed since t<sub>H</sub> (dashed magenta ring)</li>
    <li><svg width="18" height="14"><path d="M1 7H17" stroke="#1f77b4" stroke-width="1.5" stroke-dasharray="4 3"/></svg> nominal path (t = 0 plan; overlay)</li>
    <li><svg width="18" height="14"><path d="M1 7H17" stroke="#1f77b4" stroke-width="3" stroke-opacity="0.5"/></svg> actual cells visited so far (overlay)</li>
    <li><svg width="14" height="14"><rect width="14" height="14" fill="#f7b6b6"/><path d="M2 2L12 12M12 2L2 12" stroke="#d62728" stroke-width="2"/></svg> claimed cell, unresolved</li>
    <li><svg width="14" height="14" opacity="0.25"><rect width="14" height="14" fill="#f7b6b6"/><path d="M2 2L12 12M12 2L2 12" stroke="#d62728" stroke-width="2"/></svg> claimed cell, resolved (observed)</li>
    <li class="legend-real"><svg width="14" height="14"><rect width="14" height="14" fill="#f7b6b6"/><rect x="2" y="2" width="10" height="10" fill="#4a2511" stroke="#ff7f0e" stroke-width="1.5"/></svg> claimed cell that is a real obstacle</li>
    <li><svg width="14" height="14"><rect x="1" y="1" width="12" height="12" fill="none" stroke="#1f77b4" stroke-dasharray="2 2"/></svg> sensing square (radius &rho;)</li>
    <li><svg width="14" height="14"><path d="M1 7H13" stroke="#1f77b4" stroke-width="2"/></svg> planned path</li>
    <li><svg width="14" height="14"><path d="M7 1L13 7L7 13L1 7Z" fill="none" stroke="#1f77b4" stroke-width="1.5"/></svg> stand-off</li>
    <li id="legend-roles">roles (letter beside the robot, ring colour): </li>
  </ul>
  <p class="help">Strip under each map: excess moves (moves since t<sub>H</sub> minus the nominal paths' moves over the same steps; D<sub>m</sub> at the end), unresolved claimed cells |X<sub>t</sub>| and coverage; the grey line is t<sub>H</sub>, the black line the current step.
  Log: <b>route</b> = robots whose route changed at that step (from the recorded plans); <b>verified</b> = a claimed cluster fully observed.</p>
  <p class="help">Keys: &larr; / &rarr; step, shift+arrow 10 steps, space play/pause, Home / End. Click a log entry to jump to it.
  SOC counts moves since t<sub>H</sub>; coverage is the observed share of the claimed set X; unresolved is |X<sub>t</sub>|.</p>
</footer>
<script type="application/json" id="vah-data">__DATA__</script>
<script>__JS__</script>
</body>
</html>
"""

_CSS = """
*{box-sizing:border-box}
body{margin:0;font-family:system-ui,-apple-system,"Segoe UI",sans-serif;font-size:13px;color:#222;background:#f4f4f4}
header{position:sticky;top:0;z-index:2;background:#fff;border-bottom:1px solid #ccc;padding:6px 10px}
h1{font-size:15px;margin:0 0 4px 0}
#controls{display:flex;flex-wrap:wrap;gap:6px;align-items:center}
#slider{flex:1 1 300px;min-width:200px}
#tlabel{font-variant-numeric:tabular-nums;min-width:90px}
.layers label{margin-left:6px}
#notes{color:#a33}
#panels{display:flex;flex-wrap:wrap;gap:10px;padding:10px}
.panel{flex:1 1 0;min-width:420px;background:#fff;border:1px solid #ccc;border-radius:4px;padding:6px}
.panel h2{font-size:14px;margin:0 0 4px 0}
.panel h2 small{font-weight:normal;color:#666}
.panel svg.grid{width:100%;height:auto;max-height:72vh;display:block;background:#fff}
.counters{display:flex;flex-wrap:wrap;gap:12px;margin:4px 0;font-variant-numeric:tabular-nums}
.counters b{font-weight:600}
.finished{color:#666;font-style:italic}
.final{color:#555;font-size:12px;margin-bottom:4px}
ol.log{list-style:none;margin:0;padding:0;max-height:220px;overflow-y:auto;border-top:1px solid #ddd;font-size:12px}
ol.log li{padding:1px 4px;cursor:pointer;border-bottom:1px solid #f0f0f0}
ol.log li.future{color:#aaa}
ol.log li.now{background:#fff3c4}
ol.log li .lt{display:inline-block;min-width:42px;color:#666}
ol.log li .ans{display:block;margin-left:46px;color:#555;white-space:pre-wrap;overflow-wrap:anywhere}
ol.log li[data-type=verify]{border-left:3px solid #2ca02c}
ol.log li[data-type=claim]{border-left:3px solid #d62728}
ol.log li[data-type^=E]{border-left:3px solid #ff7f0e}
ol.log li[data-type=route]{border-left:3px solid #e7298a}
ol.log li[data-type=verified]{border-left:3px solid #1f77b4}
svg.strip{width:100%;height:auto;display:block;margin-top:4px;background:#fafafa;border:1px solid #e4e4e4}
#legend-roles b{margin-right:12px;font-weight:600}
ol.log li.future .ans{color:#bbb}
footer{padding:0 10px 10px 10px}
footer h2{font-size:14px;margin:4px 0}
footer ul{list-style:none;padding:0;margin:0;display:flex;flex-wrap:wrap;gap:4px 16px}
footer li svg{vertical-align:middle}
.help{color:#555}
.robot text{pointer-events:none}
"""

_JS = r"""
"use strict";
(function () {
  const DATA = JSON.parse(document.getElementById("vah-data").textContent);
  const TR = DATA.traces, COLORS = DATA.colors, RC = DATA.role_colors, RA = DATA.role_abbrev, RM = DATA.role_meaning || {};
  const HALO = "#e7298a", CARRY = "#f2c14e";
  const C = 16, NS = "http://www.w3.org/2000/svg";
  const nSteps = Math.max.apply(null, TR.map(function (tr) { return tr.steps.length; }));
  const color = function (i) { return COLORS[i % COLORS.length]; };
  const key = function (c) { return c[0] + "," + c[1]; };
  const EVENT_NAMES = { E0: "incidental scan", E1: "verify watch resolved", E2: "robot drop-off", E3: "close" };
  let cur = 0, timer = null;

  function svg(tag, attrs, parent) {
    const e = document.createElementNS(NS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function h(tag, attrs, parent, text) {
    const e = document.createElement(tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }
  function fmt(v) { return (v === null || v === undefined) ? "-" : (typeof v === "number" && !Number.isInteger(v) ? v.toFixed(2) : String(v)); }
  function same(a, b) { return a[0] === b[0] && a[1] === b[1]; }

  // Everything that does not depend on the step is computed once per trace.
  function prepare(tr) {
    const n = tr.robots.length, steps = tr.steps;
    const t0 = (tr.t_H === null || tr.t_H === undefined) ? 0 : tr.t_H;
    const soc = [0];
    for (let k = 1; k < steps.length; k++) {
      let m = 0;
      if (k > t0) for (let i = 0; i < n; i++) if (!same(steps[k - 1].positions[i], steps[k].positions[i])) m++;
      soc.push(soc[k - 1] + m);
    }
    const plans = [];
    for (let i = 0; i < n; i++) plans.push([]);
    steps.forEach(function (s, k) {
      if (!s.plans) return;
      for (const rid in s.plans) { const i = Number(rid); if (i >= 0 && i < n) plans[i].push([k, s.plans[rid]]); }
    });
    const cluster = {};
    for (const q of tr.clusters || []) for (const c of q.cells || []) cluster[key(c)] = q;
    for (const inj of tr.injections || []) for (const q of inj.clusters || []) for (const c of q.cells || []) cluster[key(c)] = q;
    // every claimed cell with the step it was claimed at (later claims of repeated claims) and its truth
    const claimAt = [], realSet = new Set();
    const inj = tr.injections || [];
    if (inj.length > 1) {
      for (const i of inj) { for (const c of i.cells || []) claimAt.push([c, i.t]); for (const c of i.real || []) realSet.add(key(c)); }
    } else {
      for (const c of tr.claim || []) claimAt.push([c, tr.t_H]);
      for (const c of tr.real || []) realSet.add(key(c));
    }
    return { n: n, t0: t0, soc: soc, plans: plans, claim: tr.claim || [], claimAt: claimAt, real: realSet,
             calls: tr.verifier_calls || [], cluster: cluster };
  }

  function planAt(P, i, t) {
    let best = null;
    for (const c of P.plans[i]) { if (c[0] <= t) best = c; else break; }
    if (!best) return null;
    const rest = best[1].slice(t - best[0]);
    return rest.length ? rest : best[1].slice(-1);
  }

  function describe(ev, P) {
    const rs = Array.isArray(ev.robots) ? " robots [" + ev.robots.join(", ") + "]" : "";
    switch (ev.type) {
      case "claim": {
        const cells = Array.isArray(ev.cells) ? ev.cells.length : ev.cells;
        const cl = Array.isArray(ev.clusters) ? ev.clusters.length : ev.clusters;
        return ["claim injected: " + fmt(cells) + " cells in " + fmt(cl) + " cluster(s)", null];
      }
      case "delivered": return ["robot " + ev.robot + " delivered", null];
      case "guard_wait": return ["guard wait: robot " + ev.robot + (ev.reason ? " (" + ev.reason + ")" : ""), null];
      case "verify": {
        const call = (typeof ev.call === "number") ? P.calls[ev.call] : null;
        return ["V call #" + fmt(ev.call) + (ev.event ? " on " + ev.event : "") + rs, call ? callText(call) : null];
      }
      default: {
        if (/^E[0-3]$/.test(ev.type)) return [ev.type + " (" + EVENT_NAMES[ev.type] + "):" + rs, null];
        const rest = Object.assign({}, ev); delete rest.type; delete rest.t;
        return [ev.type + " " + JSON.stringify(rest), null];
      }
    }
  }
  // V's answer in words: one "r<i> Role -> (x, y)" per assignment, then its notes.
  function answerText(ans) {
    if (ans === null || ans === undefined) return "none";
    const list = Array.isArray(ans) ? ans : (Array.isArray(ans.assignments) ? ans.assignments : null);
    if (!list) return JSON.stringify(ans);
    let s = list.map(function (a) {
      if (!a || typeof a !== "object") return JSON.stringify(a);
      let t = "r" + fmt(a.robot) + " " + fmt(a.role);
      if (Array.isArray(a.standoff)) t += " \u2192 (" + a.standoff.join(", ") + ")";
      return t;
    }).join(", ");
    if (ans.notes && ans.notes.length) s += "; notes: " + ans.notes.join("; ");
    return s;
  }
  function callText(call) {
    let s = "answer: " + answerText(call.answer);
    if (s.length > 600) s = s.slice(0, 600) + " ...";
    s += "  | valid: " + fmt(call.valid);
    if (call.attempts !== undefined && call.attempts !== null) s += ", attempts: " + fmt(call.attempts);
    if (Array.isArray(call.llm_attempts)) s += ", LLM answers: " + call.llm_attempts.length + " (" +
      call.llm_attempts.filter(function (a) { return a && a.valid === true; }).length + " valid)";
    if (call.fallback) s += ", FALLBACK" + (call.answered_by ? " to " + fmt(call.answered_by) : "") + ": " +
      (call.fallback_why ? String(call.fallback_why).slice(0, 300) : (typeof call.fallback === "string" ? call.fallback : JSON.stringify(call.fallback)));
    if (call.violations && call.violations.length) s += ", violations: " + JSON.stringify(call.violations).slice(0, 300);
    if (call.module) s = "V = " + call.module + "; " + s;
    return s;
  }
  function buildPanel(tr, k) {
    const P = prepare(tr), W = tr.width, H = tr.height;
    const sec = h("section", { "class": "panel", "data-trace": k }, document.getElementById("panels"));
    const h2 = h("h2", {}, sec, tr.name + " ");
    h("small", {}, h2, [tr.category, "seed " + fmt(tr.seed), "t_H = " + fmt(tr.t_H), "status " + fmt(tr.status)].join(" \u00b7 ")
      + (tr.error ? " (" + tr.error + ")" : ""));
    const m = tr.metrics || {};
    h("div", { "class": "final" }, sec, "final: SOC " + fmt(m.soc) + ", SOC(T_V) " + fmt(m.soc_tv) + ", makespan " + fmt(m.makespan) +
      ", coverage " + fmt(m.coverage) + ", T_M " + fmt(m.T_M) + ", T_V " + fmt(m.T_V) + ", D_m " + fmt(m.excess));
    const root = svg("svg", { "class": "grid", viewBox: "0 0 " + W * C + " " + H * C, "data-trace": k,
      width: W * C, height: H * C }, sec);
    svg("rect", { x: 0, y: 0, width: W * C, height: H * C, fill: "#fff" }, root);
    // One path per kind keeps the static layer to a handful of DOM nodes.
    let walls = "", shelves = "";
    for (const c of tr.blocked || []) {
      const d = "M" + c[0] * C + " " + c[1] * C + "h" + C + "v" + C + "h-" + C + "z";
      if (c[0] === 0 || c[1] === 0 || c[0] === W - 1 || c[1] === H - 1) walls += d; else shelves += d;
    }
    svg("path", { d: walls || "M0 0", fill: "#3a3a3a" }, root);
    svg("path", { d: shelves || "M0 0", fill: "#8d8d8d" }, root);
    const own = {};
    tr.robots.forEach(function (r, i) { own[key(r.dropoff)] = i; });
    for (const c of tr.dropoffs || []) {
      if (key(c) in own) continue;
      svg("rect", { x: c[0] * C + 1, y: c[1] * C + 1, width: C - 2, height: C - 2, fill: "none", stroke: "#b0b0b0" }, root);
    }
    tr.robots.forEach(function (r, i) {
      svg("rect", { "class": "dropoff", "data-robot": i, x: r.dropoff[0] * C + 1, y: r.dropoff[1] * C + 1,
        width: C - 2, height: C - 2, fill: color(i), "fill-opacity": 0.45 }, root);
    });
    (tr.pickups || []).forEach(function (c, s) {
      svg("rect", { "class": "pickup", x: c[0] * C, y: c[1] * C, width: C, height: C, fill: "#f2c14e", stroke: "#8a6d1d" }, root);
      const t = svg("text", { x: c[0] * C + C / 2, y: c[1] * C - 3, "font-size": 11, "font-weight": "bold",
        "text-anchor": "middle" }, root);
      t.textContent = "S" + s;
    });
    const layers = {};
    for (const name of ["claim", "sense", "overlay", "paths", "stand", "robots"]) layers[name] = svg("g", { "class": "layer-" + name }, root);
    layers.overlay.style.display = "none";  // off until the "nominal vs actual" box is ticked
    const nominal = (tr.derived || {}).nominal;
    const actual = [];
    for (let i = 0; i < P.n; i++) {
      if (nominal && nominal[i]) svg("polyline", { "class": "nominal", "data-robot": i, fill: "none", stroke: color(i),
        "stroke-width": 1.5, "stroke-dasharray": "5 4", points: nominal[i].map(function (c) { return (c[0] * C + C / 2) + "," + (c[1] * C + C / 2); }).join(" ") }, layers.overlay);
      actual.push(svg("polyline", { "class": "actual", "data-robot": i, fill: "none", stroke: color(i), "stroke-width": 4,
        "stroke-opacity": 0.45, "stroke-linejoin": "round", "stroke-linecap": "round" }, layers.overlay));
    }
    const robots = [];
    for (let i = 0; i < P.n; i++) {
      const g = svg("g", { "class": "robot", "data-trace": k, "data-robot": i }, layers.robots);
      const halo = svg("circle", { "class": "halo", r: C * 0.62, fill: "none", stroke: HALO, "stroke-width": 2,
        "stroke-dasharray": "3 2", display: "none" }, g);
      const circ = svg("circle", { r: C * 0.42, fill: color(i), stroke: "#000", "stroke-width": 1 }, g);
      const letter = svg("text", { "class": "rid", y: 3.5, "font-size": i < 10 ? 9 : 7, "font-weight": "bold", "text-anchor": "middle", fill: "#fff" }, g);
      letter.textContent = String(i);
      const carry = svg("circle", { "class": "carry", cx: -C * 0.3, cy: C * 0.3, r: C * 0.17, fill: CARRY, stroke: "#000",
        "stroke-width": 0.6, display: "none" }, g);
      const role = svg("text", { "class": "role", x: C * 0.45, y: -C * 0.45, "font-size": 10, "font-weight": "bold" }, g);
      svg("title", {}, g).textContent = "robot " + i;
      robots.push({ g: g, circ: circ, letter: letter, role: role, title: g.lastChild, halo: halo, carry: carry });
    }
    const cnt = h("div", { "class": "counters" }, sec);
    const counters = {};
    for (const [name, label] of [["t", "t"], ["soc", "SOC"], ["coverage", "coverage"], ["unresolved", "unresolved"],
      ["delivered", "delivered"], ["changed", "routes changed"], ["roles", "roles"]]) {
      const span = h("span", {}, cnt, label + " ");
      counters[name] = h("b", { "data-counter": name, "data-trace": k }, span, "-");
    }
    const fin = h("span", { "class": "finished" }, cnt, "");
    const strip = buildStrip(sec, tr, k);
    // The event log: every step event, plus V's calls no verify event points at.
    const log = h("ol", { "class": "log", "data-trace": k }, sec);
    const items = [], used = {};
    tr.steps.forEach(function (s) {
      for (const ev of s.events || []) {
        const t = (typeof ev.t === "number") ? ev.t : s.t;
        if (ev.type === "verify" && typeof ev.call === "number") used[ev.call] = true;
        items.push([t, describe(ev, P), ev.type]);
      }
    });
    P.calls.forEach(function (call, c) {
      if (!used[c]) items.push([typeof call.t === "number" ? call.t : 0, ["V call #" + c + (call.event ? " on " + call.event : "") +
        (Array.isArray(call.robots) ? " robots [" + call.robots.join(", ") + "]" : ""), callText(call)], "verify"]);
    });
    const D = tr.derived || {};
    for (const rc of D.routes || []) {
      const t = rc[0], rs = rc[1];
      const what = rs.length + " route" + (rs.length === 1 ? "" : "s") + " changed" + (t === tr.t_H ? " at t_H" : "");
      items.push([t, [what + ": robots [" + rs.join(", ") + "]", null], "route"]);
    }
    for (const v of D.verified || []) {
      items.push([v[0], ["cluster " + v[1] + " verified (I(q) = " + v[2] + ", " + v[3] + " cell" + (v[3] === 1 ? "" : "s") +
        "): fully observed", null], "verified"]);
    }
    // stable: at one step the claim comes first, then routes, then the rest
    const rank = function (ty) { return ty === "claim" ? 0 : (ty === "route" ? 1 : 2); };
    items.sort(function (a, b) { return (a[0] - b[0]) || (rank(a[2]) - rank(b[2])); });
    const lis = items.map(function (it) {
      const li = h("li", { "data-t": it[0], "data-type": it[2] }, log);
      h("span", { "class": "lt" }, li, "t=" + it[0]);
      li.appendChild(document.createTextNode(it[1][0]));
      if (it[1][1]) h("span", { "class": "ans" }, li, it[1][1]);
      li.addEventListener("click", function () { stop(); setStep(it[0]); });
      return li;
    });
    if (!lis.length) h("li", { "class": "future" }, log, "no events");
    return { tr: tr, P: P, layers: layers, robots: robots, counters: counters, fin: fin, log: log, lis: lis,
      actual: actual, strip: strip };
  }

  // The time-series strip: one row per series, its own scale, t_H and the current step as lines.
  function buildStrip(sec, tr, k) {
    const S = (tr.derived || {}).series || {}, T = tr.steps.length;
    const Wd = 600, rowH = 34, left = 150, right = 54, top = 4;
    const rows = [["excess", "excess moves", function (v) { return String(v); }],
      ["unresolved", "unresolved claimed cells", function (v) { return String(v); }],
      ["coverage", "coverage", function (v) { return (100 * v).toFixed(0) + "%"; }]];
    const root = svg("svg", { "class": "strip", "data-trace": k, viewBox: "0 0 " + Wd + " " + (rows.length * rowH + top * 2) }, sec);
    const x = function (t) { return left + (T > 1 ? t / (T - 1) : 0) * (Wd - left - right); };
    const th = tr.t_H;
    const out = { x: x, values: {}, labels: {} };
    rows.forEach(function (row, r) {
      const name = row[0], vals = S[name] || [], y0 = top + r * rowH;
      const nums = vals.filter(function (v) { return v !== null && v !== undefined; });
      const lo = Math.min(0, Math.min.apply(null, nums.length ? nums : [0])), hi = Math.max.apply(null, nums.length ? nums : [1]);
      const span = (hi - lo) || 1;
      const y = function (v) { return y0 + rowH - 6 - (v - lo) / span * (rowH - 12); };
      svg("rect", { x: left, y: y0 + 2, width: Wd - left - right, height: rowH - 4, fill: "#fff", stroke: "#ddd" }, root);
      svg("text", { x: 4, y: y0 + rowH / 2 + 4, "font-size": 11 }, root).textContent = row[1];
      svg("text", { x: left - 4, y: y0 + 11, "font-size": 8, "text-anchor": "end", fill: "#777" }, root).textContent = row[2](hi);
      svg("text", { x: left - 4, y: y0 + rowH - 4, "font-size": 8, "text-anchor": "end", fill: "#777" }, root).textContent = row[2](lo);
      let pts = "";
      vals.forEach(function (v, t) { if (v !== null && v !== undefined) pts += x(t) + "," + y(v) + " "; });
      svg("polyline", { "class": "series", "data-series": name, points: pts.trim(), fill: "none",
        stroke: name === "excess" ? HALO : (name === "unresolved" ? "#d62728" : "#1f77b4"), "stroke-width": 1.5 }, root);
      const lab = svg("text", { "class": "now", "data-series": name, "data-trace": k, x: Wd - right + 4, y: y0 + rowH / 2 + 4,
        "font-size": 11, "font-weight": "bold" }, root);
      out.values[name] = vals;
      out.labels[name] = [lab, row[2]];
    });
    if (th !== null && th !== undefined) svg("line", { x1: x(th), x2: x(th), y1: top, y2: top + rows.length * rowH, stroke: "#999",
      "stroke-dasharray": "2 2" }, root);
    if (!nums_ok(S.excess)) svg("text", { x: left + 6, y: top + 20, "font-size": 10, fill: "#a33" }, root).textContent =
      "no nominal plans in this trace (recorded without plans): no excess series";
    out.cursor = svg("line", { "class": "cursor", y1: top, y2: top + rows.length * rowH, stroke: "#000" }, root);
    return out;
  }
  function nums_ok(vals) { return Array.isArray(vals) && vals.some(function (v) { return v !== null && v !== undefined; }); }

  function drawPanel(p, t) {
    const tr = p.tr, P = p.P, last = tr.steps.length - 1, tt = Math.min(t, last), s = tr.steps[tt];
    const n = P.n, L = p.layers;
    const delivered = s.delivered || [], carrying = s.carrying || [], roles = s.roles || null;
    // Claimed cells: nothing before t_H; afterwards resolved = not in X_t any more.
    L.claim.replaceChildren();
    if (tr.t_H !== null && tr.t_H !== undefined && tt >= tr.t_H) {
      const left = new Set((s.unresolved || []).map(key));
      for (const ca of P.claimAt) {
        const c = ca[0];
        if (ca[1] > tt) continue;
        const un = left.has(key(c)), real = P.real.has(key(c));
        const g = svg("g", { "class": un ? "claim unresolved" : "claim resolved", "data-x": c[0], "data-y": c[1],
          opacity: un ? 1 : 0.22 }, L.claim);
        const x = c[0] * C, y = c[1] * C, q = P.cluster[key(c)];
        svg("title", {}, g).textContent = "claimed (" + c[0] + ", " + c[1] + ")" +
          (q ? ", cluster " + q.id + ", I(q) = " + q.impact : "") + (un ? ", unresolved" : ", resolved") +
          (real ? ", a real obstacle" : "");
        svg("rect", { x: x, y: y, width: C, height: C, fill: "#f7b6b6" }, g);
        svg("path", { d: "M" + (x + 3) + " " + (y + 3) + "L" + (x + C - 3) + " " + (y + C - 3) + "M" + (x + C - 3) + " " + (y + 3) +
          "L" + (x + 3) + " " + (y + C - 3), stroke: "#d62728", "stroke-width": 2 }, g);
        if (real) {  // a real obstacle: a dark square, drawn whether observed or not
          g.setAttribute("opacity", 1);
          g.setAttribute("class", g.getAttribute("class") + " real");
          svg("rect", { x: x + 2, y: y + 2, width: C - 4, height: C - 4, fill: "#4a2511", stroke: "#ff7f0e", "stroke-width": 1.5 }, g);
        }
      }
    }
    L.sense.replaceChildren();
    const rho = tr.rho || 0;
    if (rho > 0) s.positions.forEach(function (c, i) {
      if (delivered[i]) return;
      svg("rect", { x: (c[0] - rho) * C, y: (c[1] - rho) * C, width: (2 * rho + 1) * C, height: (2 * rho + 1) * C,
        fill: "none", stroke: color(i), "stroke-dasharray": "3 3", "stroke-opacity": 0.7 }, L.sense);
    });
    L.paths.replaceChildren();
    for (let i = 0; i < n; i++) {
      if (delivered[i]) continue;
      const path = planAt(P, i, tt);
      if (!path || path.length < 2) continue;
      svg("polyline", { "class": "plan", "data-robot": i, points: path.map(function (c) { return (c[0] * C + C / 2) + "," + (c[1] * C + C / 2); }).join(" "),
        fill: "none", stroke: color(i), "stroke-width": 2, "stroke-opacity": 0.7, "stroke-linejoin": "round" }, L.paths);
    }
    L.stand.replaceChildren();
    (s.standoffs || []).forEach(function (c, i) {
      if (!c) return;
      const x = c[0] * C + C / 2, y = c[1] * C + C / 2, r = C * 0.4;
      svg("path", { "class": "standoff", "data-robot": i, d: "M" + x + " " + (y - r) + "L" + (x + r) + " " + y + "L" + x + " " + (y + r) + "L" + (x - r) + " " + y + "Z",
        fill: "none", stroke: color(i), "stroke-width": 2 }, L.stand);
    });
    // overlay: the cells visited up to now
    p.actual.forEach(function (pl, i) {
      let pts = "";
      for (let k2 = 0; k2 <= tt; k2++) { const c = tr.steps[k2].positions[i]; pts += (c[0] * C + C / 2) + "," + (c[1] * C + C / 2) + " "; }
      pl.setAttribute("points", pts.trim());
    });
    const from = (tr.derived || {}).changed_from || [];
    let nChanged = 0;
    const roleCount = {};
    p.robots.forEach(function (R, i) {
      const c = s.positions[i], role = roles ? roles[i] : null;
      R.g.setAttribute("transform", "translate(" + (c[0] * C + C / 2) + "," + (c[1] * C + C / 2) + ")");
      R.g.setAttribute("data-x", c[0]);
      R.g.setAttribute("data-y", c[1]);
      R.g.setAttribute("data-carrying", carrying[i] ? "1" : "0");
      R.g.setAttribute("data-role", role || "");
      R.carry.setAttribute("display", (carrying[i] && !delivered[i]) ? "inline" : "none");
      const ch = from[i] !== null && from[i] !== undefined && tt >= from[i];
      R.halo.setAttribute("display", ch ? "inline" : "none");
      R.g.setAttribute("data-changed", ch ? "1" : "0");
      if (ch) nChanged++;
      R.circ.setAttribute("stroke", role ? (RC[role] || "#000") : "#000");
      R.circ.setAttribute("stroke-width", role ? 2.5 : 1);
      R.role.textContent = role ? (RA[role] || role.charAt(0)) : "";
      R.role.setAttribute("fill", role ? (RC[role] || "#000") : "#000");
      R.title.textContent = "robot " + i + " at (" + c[0] + ", " + c[1] + ")" + (role ? " " + role : "") + (carrying[i] && !delivered[i] ? " carrying" : "") +
        (ch ? " route changed at t = " + from[i] : "") + (delivered[i] ? " delivered" : "");
      if (role) roleCount[role] = (roleCount[role] || 0) + 1;
    });
    const K = p.counters;
    K.t.textContent = String(tt);
    K.soc.textContent = String(P.soc[tt]);
    const past = tr.t_H !== null && tr.t_H !== undefined && tt >= tr.t_H;
    const claimedNow = P.claimAt.filter(function (ca) { return ca[1] <= tt; }).length;
    K.coverage.textContent = (past && claimedNow) ? ((claimedNow - (s.unresolved || []).length) / claimedNow).toFixed(2) : "-";
    K.unresolved.textContent = String((s.unresolved || []).length);
    K.delivered.textContent = delivered.filter(Boolean).length + "/" + n;
    K.roles.textContent = roles ? Object.keys(roleCount).sort().map(function (r) { return r + " " + roleCount[r]; }).join(", ") : "-";
    p.fin.textContent = t > last ? "finished at t = " + last : "";
    K.changed.textContent = String(nChanged);
    const st = p.strip;
    st.cursor.setAttribute("x1", st.x(tt));
    st.cursor.setAttribute("x2", st.x(tt));
    for (const name in st.labels) {
      const v = st.values[name][tt], lab = st.labels[name];
      lab[0].textContent = (v === null || v === undefined) ? "-" : lab[1](v);
      lab[0].setAttribute("data-value", (v === null || v === undefined) ? "" : String(v));
    }
    let now = null;
    for (const li of p.lis) {
      const lt = Number(li.getAttribute("data-t"));
      li.className = lt < tt ? "past" : (lt === tt ? "now" : "future");
      if (lt <= tt) now = li;
    }
    // Scroll the log box only (scrollIntoView would scroll the whole page).
    if (now) p.log.scrollTop = Math.max(0, now.offsetTop - p.log.offsetTop - p.log.clientHeight + now.offsetHeight + 4);
    else p.log.scrollTop = 0;
  }

  const panels = TR.map(buildPanel);
  const slider = document.getElementById("slider"), tlabel = document.getElementById("tlabel");
  const playBtn = document.getElementById("play"), speed = document.getElementById("speed");
  slider.max = String(nSteps - 1);
  const notes = document.getElementById("notes");
  for (const note of DATA.notes) h("div", {}, notes, "note: " + note);
  // the real-obstacle glyph is listed only when some trace has real cells (partly true claims)
  if (!panels.some(function (p) { return p.P.real.size > 0; })) {
    for (const li of document.querySelectorAll("#legend .legend-real")) li.remove();
  }
  const legendRoles = document.getElementById("legend-roles");
  for (const r in RA) {
    const b = h("b", { style: "color:" + RC[r], "data-role": r }, legendRoles, RA[r] + " = " + (RM[r] || r));
    b.title = r;
  }

  function setStep(t) {
    t = Math.max(0, Math.min(nSteps - 1, Math.round(Number(t)) || 0));
    cur = t;
    slider.value = String(t);
    const th = TR[0].t_H;
    tlabel.textContent = "t = " + t + " / " + (nSteps - 1) + ((th !== null && th !== undefined) ? "  (t_H = " + th + ")" : "");
    panels.forEach(function (p) { drawPanel(p, t); });
    document.body.setAttribute("data-step", String(t));
  }
  function stop() { if (timer !== null) { clearInterval(timer); timer = null; } playBtn.innerHTML = "&#9654; play"; }
  function play() {
    if (timer !== null) return;
    if (cur >= nSteps - 1) setStep(0);
    playBtn.innerHTML = "&#10074;&#10074; pause";
    timer = setInterval(function () { if (cur >= nSteps - 1) stop(); else setStep(cur + 1); }, Number(speed.value));
  }
  function toggle() { if (timer === null) play(); else stop(); }

  slider.addEventListener("input", function () { stop(); setStep(slider.value); });
  slider.addEventListener("change", function () { setStep(slider.value); });
  playBtn.addEventListener("click", toggle);
  document.getElementById("prev").addEventListener("click", function () { stop(); setStep(cur - 1); });
  document.getElementById("next").addEventListener("click", function () { stop(); setStep(cur + 1); });
  document.getElementById("jump-th").addEventListener("click", function () { stop(); const th = TR[0].t_H; setStep(th === null ? 0 : th); });
  speed.addEventListener("change", function () { if (timer !== null) { stop(); play(); } });
  document.querySelectorAll("input[data-layer]").forEach(function (cb) {
    cb.addEventListener("change", function () {
      const name = cb.getAttribute("data-layer");
      panels.forEach(function (p) { p.layers[name === "roles" ? "stand" : name].style.display = cb.checked ? "" : "none"; });
      if (name === "overlay") document.body.setAttribute("data-overlay", cb.checked ? "1" : "0");
      if (name === "roles") document.querySelectorAll(".robot .role").forEach(function (e) { e.style.display = cb.checked ? "" : "none"; });
    });
  });
  document.addEventListener("keydown", function (e) {
    if (e.target === slider && (e.key === "ArrowLeft" || e.key === "ArrowRight") && !e.shiftKey) return; // the slider steps itself
    if (e.target && e.target.tagName === "SELECT") return;
    const big = e.shiftKey ? 10 : 1;
    if (e.key === "ArrowRight") { stop(); setStep(cur + big); }
    else if (e.key === "ArrowLeft") { stop(); setStep(cur - big); }
    else if (e.key === " ") { toggle(); }
    else if (e.key === "Home") { stop(); setStep(0); }
    else if (e.key === "End") { stop(); setStep(nSteps - 1); }
    else return;
    e.preventDefault();
  });
  window.vahReplay = { setStep: setStep, step: function () { return cur; }, nSteps: nSteps, play: play, stop: stop };
  setStep(0);
})();
"""
