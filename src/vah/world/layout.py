"""A warehouse layout: the grid plus its pickup stations P, drop-offs D and start cells.

The grid is a MovingAI ``.map`` file; the stations live in a small TOML side file
(``pickups``, ``dropoffs``, ``starts``, each a list of ``[x, y]``; optional ``map``
naming the grid file relative to the side file; optional ``paired_dropoffs = true``
when drop-off i belongs to robot i, as in a MovingAI scenario where line i gives
agent i's start and goal). Layouts are data, never code.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from vah.errors import LayoutError
from vah.files import loads_toml, read_text
from vah.world.grid import INF, Cell, Grid, read_map

DEFAULT_LAYOUT = "warehouse-48x28"


@dataclass(frozen=True)
class Layout:
    """Grid + stations. ``source`` names the files for messages; ``generated`` is True
    when the stations were drawn for a map without a side file; ``paired_dropoffs`` is
    True when ``dropoffs[i]`` is robot i's drop-off (a MovingAI scenario's goals, line by
    line), so the t = 0 allocation chooses only the pickup stations."""

    grid: Grid
    pickups: tuple[Cell, ...]
    dropoffs: tuple[Cell, ...]
    starts: tuple[Cell, ...]
    source: str = "<layout>"
    generated: bool = False
    map_path: str | None = field(default=None, compare=False)
    paired_dropoffs: bool = False

    @property
    def name(self) -> str:
        return Path(self.source).stem

    def check_fleet(self, robots: int) -> None:
        """Raise `LayoutError` when the layout cannot host ``robots`` robots."""
        if robots < 1:
            raise LayoutError(f"{self.source}: a fleet needs at least 1 robot, got {robots}")
        if len(self.dropoffs) < robots:
            raise LayoutError(
                f"{self.source}: too few drop-offs for the fleet: {len(self.dropoffs)} listed, "
                f"{robots} robots need one each"
            )
        if len(self.starts) < robots:
            raise LayoutError(
                f"{self.source}: too few start cells for the fleet: {len(self.starts)} listed, "
                f"{robots} robots"
            )

    def to_toml(self, map_name: str | None = None) -> str:
        def cells(cs: tuple[Cell, ...]) -> str:
            return "[\n" + "".join(f"    [{x}, {y}],\n" for x, y in cs) + "]"

        head = f'map = "{map_name}"\n\n' if map_name else ""
        if self.paired_dropoffs:
            head += (
                "# drop-off i is robot i's (the lines of a MovingAI scenario, in "
                "order)\npaired_dropoffs = true\n\n"
            )
        return (
            "# vah layout side file: stations as [x, y], (0, 0) upper left, x the column.\n"
            + head
            + f"pickups = {cells(self.pickups)}\n\ndropoffs = {cells(self.dropoffs)}\n\nstarts = "
            f"{cells(self.starts)}\n"
        )


def _line_of(text: str, cell: Cell) -> int | None:
    pat = re.compile(rf"\[\s*{cell[0]}\s*,\s*{cell[1]}\s*\]")
    for i, line in enumerate(text.splitlines(), 1):
        if pat.search(line.split("#", 1)[0]):
            return i
    return None


def _where(name: str, text: str, cell: Cell) -> str:
    # only on an error: a scan of the whole text per listed cell would be quadratic
    line = _line_of(text, cell)
    return f"{name}:{line}" if line else name


def _cells(name: str, text: str, data: dict, key: str) -> tuple[Cell, ...]:
    raw = data.get(key)
    if raw is None:
        raise LayoutError(f"{name}: side file lacks '{key}' (a list of [x, y] cells)")
    if not isinstance(raw, list):
        raise LayoutError(
            f"{name}: '{key}' must be a list of [x, y] cells, got {type(raw).__name__}"
        )
    out = []
    for item in raw:
        if not (
            isinstance(item, list)
            and len(item) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in item)
        ):
            raise LayoutError(f"{name}: '{key}' entry {item!r} is not an [x, y] pair of integers")
        out.append((item[0], item[1]))
    return tuple(out)


def validate_stations(layout: Layout, text: str = "") -> None:
    """Stations on free in-bounds cells, distinct, and all mutually reachable."""
    g, name = layout.grid, layout.source
    seen: dict[Cell, str] = {}
    for kind, cells in (
        ("pickup", layout.pickups),
        ("drop-off", layout.dropoffs),
        ("start", layout.starts),
    ):
        for c in cells:
            if not g.in_bounds(c):
                raise LayoutError(
                    f"{_where(name, text, c)}: {kind} cell {c} lies outside the {g.width} x "
                    f"{g.height} grid"
                )
            if g.blocked[g.id(c)]:
                raise LayoutError(f"{_where(name, text, c)}: {kind} cell {c} is on a blocked cell")
            if kind != "start" and c in seen:
                raise LayoutError(
                    f"{_where(name, text, c)}: {kind} cell {c} is already a {seen[c]}"
                )
            if kind == "start" and c in seen and seen[c] == "start":
                raise LayoutError(f"{_where(name, text, c)}: start cell {c} is listed twice")
            seen.setdefault(c, kind)
    if not layout.pickups:
        raise LayoutError(f"{name}: no pickup stations listed")
    if not layout.dropoffs:
        raise LayoutError(f"{name}: no drop-off cells listed")
    if not layout.starts:
        raise LayoutError(f"{name}: no start cells listed")
    anchor = g.id(layout.pickups[0])
    dist = g.distances(anchor)
    for kind, cells in (
        ("pickup", layout.pickups),
        ("drop-off", layout.dropoffs),
        ("start", layout.starts),
    ):
        for c in cells:
            if dist[g.id(c)] >= INF:
                raise LayoutError(
                    f"{_where(name, text, c)}: {kind} cell {c} is unreachable from pickup "
                    f"{layout.pickups[0]}"
                )


#: Layouts shipped with the package, chosen by name (``--layout warehouse-48x28-wide``).
EMBEDDED_LAYOUTS = ("warehouse-48x28", "warehouse-48x28-wide")


def _default_paths(name: str = DEFAULT_LAYOUT) -> tuple[Path, Path]:
    base = resources.files("vah.world") / "data"
    return Path(str(base / f"{name}.toml")), Path(str(base / f"{name}.map"))


def load_side_file(path: Path, grid: Grid | None = None) -> Layout:
    text = read_text(path, "side file", LayoutError)
    data = loads_toml(text, str(path), LayoutError)
    map_path = None
    if grid is None:
        m = data.get("map")
        if not isinstance(m, str) or not m.strip() or "\x00" in m:
            raise LayoutError(f"{path}: side file lacks 'map' (the .map file it describes)")
        map_path = (path.parent / m).resolve()
        grid = read_map(map_path)
    unknown = set(data) - {"map", "pickups", "dropoffs", "starts", "name", "paired_dropoffs"}
    if unknown:
        raise LayoutError(
            f"{path}: unknown key(s) {sorted(unknown)}; expected map, pickups, dropoffs, starts, "
            "paired_dropoffs"
        )
    paired = data.get("paired_dropoffs", False)
    if not isinstance(paired, bool):
        raise LayoutError(f"{path}: 'paired_dropoffs' must be true or false, got {paired!r}")
    layout = Layout(
        grid=grid,
        pickups=_cells(str(path), text, data, "pickups"),
        dropoffs=_cells(str(path), text, data, "dropoffs"),
        starts=_cells(str(path), text, data, "starts"),
        source=str(path),
        map_path=str(map_path) if map_path else None,
        paired_dropoffs=paired,
    )
    if paired and len(layout.dropoffs) != len(layout.starts):
        raise LayoutError(
            f"{path}: paired_dropoffs needs one drop-off per start, got {len(layout.dropoffs)} "
            f"drop-offs and {len(layout.starts)} starts"
        )
    validate_stations(layout, text)
    return layout


def _largest_component(grid: Grid, free: list[int]) -> set[int]:
    """The largest 4-connected component of F (the first by smallest cell id on a tie), in
    one linear pass: a BFS per component was quadratic on maps of many small components."""
    label = [-1] * grid.size
    best: list[int] = []
    nb = grid.neighbours
    for s in free:
        if label[s] >= 0:
            continue
        label[s] = s
        comp, k = [s], 0
        while k < len(comp):
            for n in nb[comp[k]]:
                if label[n] < 0:
                    label[n] = s
                    comp.append(n)
            k += 1
        if len(comp) > len(best):
            best = comp
    return set(best)


def generate_stations(grid: Grid, robots: int, seed: int, source: str, pickups: int = 3) -> Layout:
    """Seeded stations for a bare ``.map``: in its largest component, on open cells
    (all 8 neighbours free, so a parked robot never cuts a corridor), spaced apart
    (no two 8-adjacent). Cells are drawn in a seeded random order; when that order
    leaves too little room, the map is packed row by row instead, which fits as many
    stations as this rule allows (``LayoutError`` saying how many robots fit when even
    that is too few)."""
    free = grid.free_ids()
    if not free:
        raise LayoutError(f"{source}: map has no free cell")
    best = _largest_component(grid, free)
    w = grid.width

    def open_cell(c: int) -> bool:
        x, y = c % w, c // w
        if x == 0 or y == 0 or x == w - 1 or y == grid.height - 1:
            return False
        return all(
            not grid.blocked[(y + dy) * w + x + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)
        )

    cand = sorted(c for c in best if open_cell(c))
    need = pickups + 2 * max(robots, 12)

    def pack(order: list[int], limit: int) -> list[int]:
        # greedy: take a cell unless a chosen one is among its 8 neighbours
        chosen: list[int] = []
        taken: set[int] = set()
        for c in order:
            if c in taken:
                continue
            chosen.append(c)
            x, y = c % w, c // w
            taken.update((y + dy) * w + x + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1))
            if len(chosen) == limit:
                break
        return chosen

    shuffled = list(cand)
    rng = np.random.default_rng([seed, 0x57A7])
    rng.shuffle(shuffled)
    chosen = pack(shuffled, need)
    if len(chosen) < need:
        # a seeded random packing wastes room: pack row by row (a lattice in open
        # areas, the most this rule fits on a warehouse map), then draw the roles
        chosen = pack(cand, len(cand))
        if len(chosen) < need:
            fit = max(0, (len(chosen) - pickups) // 2)
            raise LayoutError(
                f"{source}: room for {len(chosen)} spaced stations on open cells, so at most "
                f"{fit} robots ({pickups} pickups + a drop-off and a start per robot); {robots} "
                f"robots need {need}"
            )
        rng.shuffle(chosen)
        chosen = chosen[:need]
    cells = [grid.cell(c) for c in chosen]
    n = max(robots, 12)
    layout = Layout(
        grid=grid,
        pickups=tuple(cells[:pickups]),
        dropoffs=tuple(cells[pickups : pickups + n]),
        starts=tuple(cells[pickups + n :]),
        source=source,
        generated=True,
        map_path=source,
    )
    validate_stations(layout)
    return layout


def load_layout(path: str | Path | None = None, *, robots: int = 12, seed: int = 0) -> Layout:
    """Load a layout: ``None`` is the embedded default, an entry of
    ``EMBEDDED_LAYOUTS`` an embedded layout by name; a ``.toml`` is a side file
    naming its map; a ``.map`` uses the side file of the same stem beside it, or
    gets seeded generated stations (``Layout.generated`` is then True)."""
    if path is None or str(path) in EMBEDDED_LAYOUTS:
        side, mp = _default_paths(DEFAULT_LAYOUT if path is None else str(path))
        return load_side_file(side, read_map(mp))
    p = Path(path)
    if p.suffix.lower() == ".toml":
        return load_side_file(p)
    if not p.exists():
        raise LayoutError(f"{p}: no such layout file")
    grid = read_map(p)
    side = p.with_suffix(".toml")
    if side.exists():
        lay = load_side_file(side, grid)
        return Layout(
            lay.grid,
            lay.pickups,
            lay.dropoffs,
            lay.starts,
            source=lay.source,
            map_path=str(p),
            paired_dropoffs=lay.paired_dropoffs,
        )
    return generate_stations(grid, robots, seed, str(p))
