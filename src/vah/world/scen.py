"""MovingAI scenario files (``.scen``, https://movingai.com/benchmarks/formats.html).

A ``version 1`` line, then one tab-separated line per agent: bucket, map, map
width, map height, start x, start y, goal x, goal y, optimal length. ``vah run
--layout MAP --scen FILE.scen`` takes robot i's start and its drop-off from line i
(the first N lines: robot i starts on line i's start and delivers to line i's
goal, ``Layout.paired_dropoffs``); pickups come from MAP's side file or are
generated, and the t = 0 allocation chooses only each robot's pickup station. Cells
are ``(x, y)`` with ``(0, 0)`` the upper-left corner, as in the ``.map`` file and
in vah's traces.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from vah.errors import LayoutError
from vah.files import read_text
from vah.world.grid import INF, Cell, Grid
from vah.world.layout import Layout, generate_stations, load_side_file, validate_stations


@dataclass(frozen=True)
class ScenEntry:
    """One agent of a scenario."""

    bucket: int
    map: str
    width: int
    height: int
    start: Cell
    goal: Cell
    optimal: float


def parse_scen(text: str, name: str = "<scen>") -> list[ScenEntry]:
    """The entries of a ``.scen`` text; every defect names the file and line."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if not lines or lines[0].strip().lower() not in ("version 1", "version 1.0"):
        raise LayoutError(
            f"{name}:1: expected 'version 1', got {lines[0][:40]!r}"
            if lines
            else f"{name}: empty file"
        )
    out = []
    for k, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        f = line.split("\t")
        if len(f) != 9:
            f = line.split()
        if len(f) != 9:
            raise LayoutError(
                f"{name}:{k}: expected 9 tab-separated fields (bucket, map, width, height, "
                f"start x, start y, goal x, goal y, optimal length), got {len(f)}"
            )
        try:
            bucket, w, h, sx, sy, gx, gy = (int(f[i]) for i in (0, 2, 3, 4, 5, 6, 7))
            opt = float(f[8])
        except ValueError:
            raise LayoutError(
                f"{name}:{k}: a number field is not a number: {line.strip()[:80]!r}"
            ) from None
        out.append(ScenEntry(bucket, f[1], w, h, (sx, sy), (gx, gy), opt))
    if not out:
        raise LayoutError(f"{name}: no agent lines after 'version 1'")
    return out


def read_scen(path: str | Path) -> list[ScenEntry]:
    p = Path(path)
    text = read_text(p, "scenario file", LayoutError)  # bounded, regular files only, strict UTF-8
    return parse_scen(text, str(p))


def check_scen(entries: list[ScenEntry], grid: Grid, map_path: str | Path, name: str) -> None:
    """One line when the scenario is for another map or size, or a cell is blocked / outside."""
    mp = Path(map_path)
    for k, e in enumerate(entries):
        line = k + 2
        if Path(e.map).name != mp.name:
            raise LayoutError(f"{name}:{line}: scenario is for map {e.map!r}, not {mp.name!r}")
        if (e.width, e.height) != (grid.width, grid.height):
            raise LayoutError(
                f"{name}:{line}: scenario says {e.width} x {e.height}, but {mp.name} is "
                f"{grid.width} x {grid.height}"
            )
        for what, c in (("start", e.start), ("goal", e.goal)):
            if not grid.in_bounds(c):
                raise LayoutError(
                    f"{name}:{line}: {what} {c} lies outside the {grid.width} x {grid.height} grid"
                )
            if grid.blocked[grid.id(c)]:
                raise LayoutError(f"{name}:{line}: {what} {c} is on a blocked cell of {mp.name}")


def scen_layout(
    map_path: str | Path, scen_path: str | Path, robots: int, station_seed: int = 0
) -> Layout:
    """The layout of MAP with the first ``robots`` starts and goals of the scenario, paired:
    robot i starts on line i's start and its drop-off is line i's goal.

    Pickups: MAP's side file (same stem, ``.toml``) when there is one, else generated
    (seeded) on cells that are not a scenario cell.
    """
    from vah.world.grid import read_map

    mp, sp = Path(map_path), Path(scen_path)
    if mp.suffix.lower() != ".map":
        raise LayoutError(f"--scen needs --layout MAP (a MovingAI .map), got {mp}")
    grid = read_map(mp)
    entries = read_scen(sp)
    if len(entries) < robots:
        raise LayoutError(
            f"{sp}: {len(entries)} agent line(s), but N = {robots} robots need one each"
        )
    entries = entries[:robots]
    check_scen(entries, grid, mp, str(sp))
    starts = tuple(e.start for e in entries)
    goals = tuple(e.goal for e in entries)
    side = mp.with_suffix(".toml")
    if side.exists():
        pickups = load_side_file(side, grid).pickups
    else:
        pickups = generate_stations(grid, robots, station_seed, str(mp)).pickups
    clash = [c for c in pickups if c in set(goals)]
    if clash:
        raise LayoutError(
            f"{sp}: goal {clash[0]} is also a pickup station of {mp.name}; drop the line or edit "
            "the stations"
        )
    lay = Layout(
        grid,
        tuple(pickups),
        goals,
        starts,
        source=f"{mp}+{sp.name}",
        map_path=str(mp),
        paired_dropoffs=True,
    )
    validate_stations(lay)
    return lay


def write_scen(entries: list[ScenEntry]) -> str:
    """A ``.scen`` text: ``version 1`` and one tab-separated line per entry."""
    lines = ["version 1"]
    for e in entries:
        opt = f"{e.optimal:.8f}" if e.optimal != int(e.optimal) else f"{int(e.optimal)}"
        lines.append(
            "\t".join(str(v) for v in (e.bucket, e.map, e.width, e.height, *e.start, *e.goal))
            + "\t"
            + opt
        )
    return "\n".join(lines) + "\n"


def shortest(grid: Grid, a: Cell, b: Cell) -> float:
    """4-connected shortest path length (vah's motion model), or -1 when unreachable."""
    d = grid.distances(grid.id(b))[grid.id(a)]
    return -1.0 if d >= INF else float(d)
