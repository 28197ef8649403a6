"""Reading and writing trace files; a write never leaves a half-written file.

`load_trace` is the one validated loader every command that reads a trace uses
(render, animate, replay, export): a bounded read of a regular file, strict JSON
(no NaN / Infinity / 1e400, bounded nesting) and `check_shape`, so that no field
of a hostile trace can crash or exhaust a reader.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TypeGuard

from vah import native
from vah.errors import TraceError, short_repr
from vah.files import limit, loads_json, read_text
from vah.files import write_text_atomic as _write_text_atomic

REQUIRED = (
    "format",
    "version",
    "width",
    "height",
    "blocked",
    "pickups",
    "dropoffs",
    "robots",
    "method",
    "seed",
    "t_H",
    "claim",
    "steps",
    "metrics",
)


_native: Any = native.load("vah.verification._dump")


def dumps(trace: dict) -> str:
    """The trace file's text: compact JSON with sorted keys. The compiled writer gives the
    same text (a 1000-robot trace: about 60 MB, 5 CPU s through json); json writes what
    it declines (a value of another type) and raises json's errors."""
    if _native is not None:
        out = _native.sorted_json(trace)
        if out is not None:
            return out
    return json.dumps(trace, separators=(",", ":"), sort_keys=True)


def write_text_atomic(path: str | Path, text: str) -> None:
    """Atomic, symlink-following write that refuses non-regular targets (`vah.files`)."""
    _write_text_atomic(path, text)


def write_trace(trace: dict, path: str | Path) -> None:
    write_text_atomic(path, dumps(trace) + "\n")


def load_trace(path: str | Path) -> dict:
    """Read and shape-check a trace file; every defect is a `TraceError` naming the file and
    field."""
    path = Path(path)
    text = read_text(path, "trace", TraceError, limit_name="trace_bytes")
    data = loads_json(text, str(path), TraceError)
    if not isinstance(data, dict) or data.get("format") != "vah-trace":
        raise TraceError(f"{path}: not a vah trace (field 'format' must be 'vah-trace')")
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise TraceError(f"{path}: trace lacks field(s) {missing}")
    check_shape(data, str(path))
    return data


# -- shape ------------------------------------------------------------------------------


def _int(v: Any) -> TypeGuard[int]:
    return isinstance(v, int) and not isinstance(v, bool)


class _Shape:
    """Field checks of one trace; each failure names the field."""

    def __init__(self, trace: dict) -> None:
        self.w, self.h = trace["width"], trace["height"]

    def cell(self, v: Any, where: str) -> None:
        if not (isinstance(v, list) and len(v) == 2 and _int(v[0]) and _int(v[1])):
            raise TraceError(
                f"field '{where}': expected a cell [x, y] of integers, got {short_repr(v)}"
            )
        if not (0 <= v[0] < self.w and 0 <= v[1] < self.h):
            raise TraceError(
                f"field '{where}': cell {short_repr(v)} lies outside the {self.w} x {self.h} grid"
            )

    def cells(self, v: Any, where: str, most: int | None = None) -> list:
        """``v`` when it is a list of cells inside the grid (at most ``most``), else
        `TraceError`."""
        if not isinstance(v, list):
            raise TraceError(f"field '{where}': expected a list of cells, got {type(v).__name__}")
        if most is not None and len(v) > most:
            raise TraceError(f"field '{where}': {len(v)} cells, more than the grid's {most}")
        for k, c in enumerate(v):
            self.cell(c, f"{where}[{k}]")
        return v

    @staticmethod
    def per_robot(v: Any, n: int, where: str, ok, what: str) -> None:
        if v is None:
            return
        if not isinstance(v, list) or len(v) != n:
            raise TraceError(f"field '{where}': expected null or a list of {n} (one per robot)")
        for k, x in enumerate(v):
            if not ok(x):
                raise TraceError(f"field '{where}[{k}]': expected {what}, got {short_repr(x)}")


def check_shape(trace: dict, name: str = "trace") -> None:
    """Raise `TraceError` unless every field a reader uses has its documented type and range
    (docs/trace-format.md): sizes within the limits, cells inside the grid, one entry per robot."""
    try:
        _check_shape(trace)
    except TraceError as err:
        raise TraceError(f"{name}: {err}") from None


def _check_shape(tr: dict) -> None:
    for key in ("width", "height"):
        v = tr.get(key)
        if not _int(v) or v <= 0:
            raise TraceError(f"field '{key}' must be a positive integer, got {short_repr(v)}")
    cap = limit("map_cells")
    size = tr["width"] * tr["height"]
    if size > cap:
        raise TraceError(
            f"a {tr['width']} x {tr['height']} grid has {size:,} cells, over the limit of {cap:,} "
            "(raise it with VAH_MAX_MAP_CELLS)"
        )
    sh = _Shape(tr)
    for key in ("blocked", "pickups", "dropoffs", "claim", "real"):
        sh.cells(tr.get(key) or [], key, most=size)
    for key in ("method", "layout", "category", "status"):
        v = tr.get(key)
        if v is not None and not isinstance(v, str):
            raise TraceError(f"field '{key}' must be a string, got {short_repr(v)}")
    for key in ("version", "seed"):
        v = tr.get(key)
        if v is not None and not _int(v):
            raise TraceError(f"field '{key}' must be an integer, got {short_repr(v)}")
    rho = tr.get("rho", 0)
    if not _int(rho) or not 0 <= rho <= max(tr["width"], tr["height"]):
        raise TraceError(
            f"field 'rho' must be an integer in 0..{max(tr['width'], tr['height'])}, got "
            f"{short_repr(rho)}"
        )
    inj = tr.get("injections") or []
    if not isinstance(inj, list):
        raise TraceError("field 'injections' must be a list")
    for k, i in enumerate(inj):
        if not isinstance(i, dict) or not _int(i.get("t")):
            raise TraceError(f"field 'injections[{k}]' must be an object with an int 't'")
        sh.cells(i.get("cells") or [], f"injections[{k}].cells", most=size)
        sh.cells(i.get("real") or [], f"injections[{k}].real", most=size)
    robots = tr.get("robots")
    if not isinstance(robots, list) or not robots:
        raise TraceError("field 'robots' must be a non-empty list")
    if len(robots) > size:
        raise TraceError(f"field 'robots': {len(robots)} robots on {size} cells")
    npick = len(tr.get("pickups") or [])
    for i, r in enumerate(robots):
        if not isinstance(r, dict):
            raise TraceError(f"field 'robots[{i}]' must be an object")
        for key in ("start", "pickup", "dropoff"):
            if key in r or key == "dropoff":
                sh.cell(r.get(key), f"robots[{i}].{key}")
        st = r.get("station", 0)
        if not _int(st) or not 0 <= st < max(npick, 1):
            raise TraceError(
                f"field 'robots[{i}].station' must be an index into 'pickups', got {short_repr(st)}"
            )
    n = len(robots)
    steps = tr.get("steps")
    if not isinstance(steps, list) or not steps:
        raise TraceError("field 'steps' must be a non-empty list")
    most = limit("trace_steps")
    if len(steps) > most:
        raise TraceError(
            f"field 'steps': {len(steps):,} steps, over the limit of {most:,} (raise it with "
            "VAH_MAX_TRACE_STEPS)"
        )
    t_h = tr.get("t_H")
    if t_h is not None and not (_int(t_h) and 0 <= t_h < len(steps)):
        raise TraceError(
            f"field 't_H' must be null or a step 0..{len(steps) - 1}, got {short_repr(t_h)}"
        )
    for k, s in enumerate(steps):
        _check_step(sh, s, k, n)
    for key in ("metrics", "counters", "redraws", "claim_detail", "operator"):
        v = tr.get(key)
        if v is not None and not isinstance(v, dict):
            raise TraceError(f"field '{key}' must be an object, got {type(v).__name__}")
    for key in ("verifier_calls", "clusters"):
        v = tr.get(key)
        if v is not None and (not isinstance(v, list) or not all(isinstance(c, dict) for c in v)):
            raise TraceError(f"field '{key}' must be null or a list of objects")
    for q, c in enumerate(tr.get("clusters") or []):
        sh.cells(c.get("cells") or [], f"clusters[{q}].cells", most=size)


def _is_role(x: Any) -> bool:
    return x is None or (isinstance(x, str) and len(x) <= 32)


def _check_step(sh: _Shape, s: Any, k: int, n: int) -> None:
    if not isinstance(s, dict):
        raise TraceError(f"field 'steps[{k}]' must be an object")
    t = s.get("t", k)
    if t != k or not _int(t):
        raise TraceError(
            f"field 'steps[{k}].t' must equal the step's index {k}, got {short_repr(t)}"
        )
    pos = sh.cells(s.get("positions"), f"steps[{k}].positions")
    if len(pos) != n:
        raise TraceError(f"field 'steps[{k}].positions' has {len(pos)} entries for {n} robots")
    for key in ("carrying", "delivered"):
        sh.per_robot(
            s.get(key), n, f"steps[{k}].{key}", lambda x: isinstance(x, bool), "true or false"
        )
    sh.per_robot(s.get("roles"), n, f"steps[{k}].roles", _is_role, "a role name or null")

    def standoff(x: Any) -> bool:
        if x is None:
            return True
        try:
            sh.cell(x, "")
        except TraceError:
            return False
        return True

    sh.per_robot(
        s.get("standoffs"),
        n,
        f"steps[{k}].standoffs",
        standoff,
        "a cell [x, y] inside the grid or null",
    )
    sh.cells(s.get("unresolved") or [], f"steps[{k}].unresolved", most=sh.w * sh.h)
    events = s.get("events") or []
    if not isinstance(events, list) or not all(
        isinstance(e, dict) and isinstance(e.get("type"), str) for e in events
    ):
        raise TraceError(
            f"field 'steps[{k}].events' must be a list of objects with a string 'type'"
        )
    plans = s.get("plans")
    if plans is None:
        return
    if not isinstance(plans, dict):
        raise TraceError(f"field 'steps[{k}].plans' must be an object")
    for rid, path in plans.items():
        # ASCII digits: str.isdigit accepts '²', which int() does not
        if not (rid.isascii() and rid.isdigit() and len(rid) <= 9 and int(rid) < n):
            raise TraceError(
                f"field 'steps[{k}].plans' has key {short_repr(rid)}, not a robot id 0..{n - 1}"
            )
        sh.cells(path, f"steps[{k}].plans[{rid}]")
