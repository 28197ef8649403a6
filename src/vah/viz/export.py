"""Export a trace in formats other MAPF tools read. Reads only the trace.

- ``mapf-visualizer``: the input of Kei18's mapf-visualizer
  (https://github.com/Kei18/mapf-visualizer), one line per step
  ``t:(x,y),(x,y),...,`` with robot i's cell at position i (each pair followed by a
  comma, as that tool's parser expects), and the map beside it as a MovingAI
  ``.map`` (same stem), written from the trace's grid.
- ``scen``: the robots as a MovingAI scenario: start, drop-off and the
  4-connected shortest start-to-drop-off length, one line per robot.
"""

from __future__ import annotations

import re
from collections import deque
from pathlib import Path

from vah.errors import ConfigError, TraceError

FORMATS = ("mapf-visualizer", "scen")
_STEP = re.compile(r"^(\d+):(.*)$")
_POS = re.compile(r"\((\d+),(\d+)\),")


def mapf_visualizer_text(trace: dict) -> str:
    """One ``t:(x,y),...,`` line per step from t = 0."""
    return "".join(
        f"{k}:" + "".join(f"({x},{y})," for x, y in s["positions"]) + "\n"
        for k, s in enumerate(trace["steps"])
    )


def parse_mapf_visualizer(text: str, name: str = "<solution>") -> list[list[tuple[int, int]]]:
    """The configurations of a mapf-visualizer file (other lines, e.g. a header, are skipped)."""
    out: list[list[tuple[int, int]]] = []
    for k, line in enumerate(text.splitlines(), start=1):
        m = _STEP.match(line.strip())
        if not m:
            continue
        if int(m.group(1)) != len(out):
            raise TraceError(f"{name}:{k}: step {m.group(1)} out of order (expected {len(out)})")
        out.append([(int(x), int(y)) for x, y in _POS.findall(m.group(2))])
    return out


def map_text(trace: dict) -> str:
    """The trace's grid as a MovingAI ``.map`` ('@' blocked, '.' free)."""
    w, h = trace["width"], trace["height"]
    rows = [["."] * w for _ in range(h)]
    for x, y in trace.get("blocked") or []:
        rows[y][x] = "@"
    return f"type octile\nheight {h}\nwidth {w}\nmap\n" + "".join("".join(r) + "\n" for r in rows)


def _bfs(trace: dict, a: tuple[int, int], b: tuple[int, int]) -> int:
    w, h = trace["width"], trace["height"]
    blocked = {tuple(c) for c in trace.get("blocked") or []}
    seen, q = {a: 0}, deque([a])
    while q:
        c = q.popleft()
        if c == b:
            return seen[c]
        x, y = c
        for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= n[0] < w and 0 <= n[1] < h and n not in blocked and n not in seen:
                seen[n] = seen[c] + 1
                q.append(n)
    return -1


def scen_text(trace: dict, map_name: str) -> str:
    lines = ["version 1"]
    for r in trace["robots"]:
        (sx, sy), (gx, gy) = r["start"], r["dropoff"]
        lines.append(
            "\t".join(
                str(v)
                for v in (
                    0,
                    map_name,
                    trace["width"],
                    trace["height"],
                    sx,
                    sy,
                    gx,
                    gy,
                    _bfs(trace, (sx, sy), (gx, gy)),
                )
            )
        )
    return "\n".join(lines) + "\n"


def export(trace: dict, fmt: str, out: str | Path) -> list[Path]:
    """Write ``trace`` as ``fmt`` to ``out`` (and its map beside it); the files written."""
    from vah.trace.io import write_text_atomic

    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt!r}: choose from {', '.join(FORMATS)}")
    out = Path(out)
    mp = out.with_suffix(".map")
    if mp == out:
        raise ConfigError(
            f"-o {out}: the map is written beside it as .map; give another suffix (e.g. .txt)"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(mp, map_text(trace))
    body = mapf_visualizer_text(trace) if fmt == "mapf-visualizer" else scen_text(trace, mp.name)
    write_text_atomic(out, body)
    return [out, mp]
