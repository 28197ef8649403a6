"""MovingAI interop: `vah run --layout MAP --scen F.scen`, `vah export` and their round trips."""

from __future__ import annotations

from pathlib import Path

import pytest

from vah.cli import main
from vah.errors import LayoutError
from vah.trace import load_trace, validate_trace
from vah.viz.export import parse_mapf_visualizer
from vah.world.grid import parse_map, read_map
from vah.world.scen import ScenEntry, parse_scen, read_scen, scen_layout, shortest, write_scen

ROOT = Path(__file__).resolve().parent.parent
MAP = ROOT.parent / "shared" / "maps" / "warehouse-10-20-10-2-1.map"
pytestmark = pytest.mark.skipif(
    not MAP.exists(), reason="the shared maps are not beside the worktree"
)


def _scen(
    tmp: Path, n: int = 12, map_name: str = MAP.name, size: tuple[int, int] | None = None
) -> Path:
    g = read_map(MAP)
    w, h = size or (g.width, g.height)
    # spread-out free cells (every 97th): distinct, never a generated pickup on this map (checked
    # below)
    free = [g.cell(c) for c in g.free_ids()][::97]
    es = [
        ScenEntry(
            k // 10,
            map_name,
            w,
            h,
            free[2 * k],
            free[2 * k + 1],
            shortest(g, free[2 * k], free[2 * k + 1]),
        )
        for k in range(n)
    ]
    p = tmp / "wh.scen"
    p.write_text(write_scen(es))
    return p


def test_scen_text_round_trips(tmp_path):
    p = _scen(tmp_path)
    es = read_scen(p)
    assert len(es) == 12 and es[0].map == MAP.name and (es[0].width, es[0].height) == (161, 63)
    assert parse_scen(write_scen(es)) == es
    assert (
        p.read_text().splitlines()[0] == "version 1"
        and p.read_text().splitlines()[1].count("\t") == 8
    )


def test_run_with_a_scen_uses_its_cells_and_exports_round_trip(tmp_path, capsys):
    p = _scen(tmp_path)
    tr = tmp_path / "t.json"
    assert (
        main(
            [
                "run",
                "--layout",
                str(MAP),
                "--scen",
                str(p),
                "-n",
                "10",
                "-c",
                "low",
                "-m",
                "naive",
                "--trace",
                str(tr),
            ]
        )
        == 0
    )
    assert "starts and drop-offs of the first 10 line(s)" in capsys.readouterr().out
    t = load_trace(tr)
    assert validate_trace(t) == []
    es = read_scen(p)[:10]
    # line i is robot i's start
    assert [tuple(r["start"]) for r in t["robots"]] == [e.start for e in es]
    # paired per line: robot i delivers to line i's goal
    assert [tuple(r["dropoff"]) for r in t["robots"]] == [e.goal for e in es]
    assert [tuple(r["dropoff"]) for r in t["robots"]] == [tuple(c) for c in t["dropoffs"]]
    delivered = {}
    for s in t["steps"]:
        for i, (c, d) in enumerate(zip(s["positions"], s["delivered"], strict=True)):
            if d and i not in delivered:
                delivered[i] = tuple(c)  # where robot i stood when its delivery was recorded
    assert delivered == {i: e.goal for i, e in enumerate(es)}
    # mapf-visualizer: one line per step, robot i at position i
    out = tmp_path / "sol.txt"
    assert main(["export", str(tr), "--format", "mapf-visualizer", "-o", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert len(lines) == len(t["steps"]) and lines[0].startswith("0:(") and lines[0].endswith("),")
    assert parse_mapf_visualizer(out.read_text()) == [
        [tuple(c) for c in s["positions"]] for s in t["steps"]
    ]
    g = read_map(MAP)
    # the same grid beside it
    assert parse_map((tmp_path / "sol.map").read_text()).blocked == g.blocked
    # scen export -> the same starts in order and the same goals
    sc = tmp_path / "back.scen"
    assert main(["export", str(tr), "-f", "scen", "-o", str(sc)]) == 0
    back = read_scen(sc)
    # the lines themselves
    assert [(e.start, e.goal) for e in back] == [(e.start, e.goal) for e in es]
    assert all(e.optimal == shortest(g, e.start, e.goal) for e in back)
    # and it loads as a scenario of the exported map
    lay = scen_layout(tmp_path / "back.map", sc, 10)
    assert lay.starts == tuple(e.start for e in es)


@pytest.mark.parametrize(
    ("kind", "needle"),
    [
        ("map", "scenario is for map 'other.map', not 'warehouse-10-20-10-2-1.map'"),
        ("size", "scenario says 160 x 63, but warehouse-10-20-10-2-1.map is 161 x 63"),
        ("short", "2 agent line(s), but N = 10 robots need one each"),
        ("version", "expected 'version 1'"),
    ],
)
def test_mismatched_scen_fails_in_one_line(tmp_path, capsys, kind, needle):
    if kind == "map":
        p = _scen(tmp_path, map_name="other.map")
    elif kind == "size":
        p = _scen(tmp_path, size=(160, 63))
    elif kind == "short":
        p = _scen(tmp_path, n=2)
    else:
        p = tmp_path / "v.scen"
        p.write_text("version 2\n")
    assert main(["run", "--layout", str(MAP), "--scen", str(p), "-n", "10"]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err, err
    with pytest.raises(LayoutError):
        scen_layout(MAP, p, 10)


def test_scen_needs_a_map_and_export_a_known_format(tmp_path, capsys):
    p = _scen(tmp_path)
    assert main(["run", "--scen", str(p), "-n", "3"]) == 2
    assert "--scen needs --layout MAP" in capsys.readouterr().err
    tr = tmp_path / "t.json"
    assert main(["run", "-n", "3", "--trace", str(tr)]) == 0
    assert main(["export", str(tr), "-f", "nope", "-o", str(tmp_path / "x.txt")]) == 2
    assert "choose from mapf-visualizer, scen" in capsys.readouterr().err


def test_paired_side_file_round_trips_and_the_pairing_is_a_rule(tmp_path):
    from vah.claims.allocation import pinned_outcome
    from vah.claims.allocation_record import exact_outcome
    from vah.errors import ConfigError
    from vah.world.allocation_check import allocation_problems
    from vah.world.layout import load_layout

    p = _scen(tmp_path)
    lay = scen_layout(MAP, p, 6)
    assert lay.paired_dropoffs
    side = tmp_path / "paired.toml"
    side.write_text(lay.to_toml(str(MAP)))
    back = load_layout(side)
    assert back.paired_dropoffs and back.dropoffs == lay.dropoffs and back.starts == lay.starts
    out = exact_outcome(back, 6)
    g = back.grid
    assert [j.dropoff for j in out.alloc.jobs] == [g.id(c) for c in back.dropoffs]
    assert out.record.dropoffs == tuple(range(6)) and allocation_problems(back, out.alloc) == []
    swapped = out.record.model_copy(update={"dropoffs": (1, 0, 2, 3, 4, 5)})
    with pytest.raises(ConfigError, match="robot 0: its drop-off is fixed to drop-off 0"):
        pinned_outcome(back, 6, swapped)
    side.write_text(side.read_text().replace("paired_dropoffs = true", "paired_dropoffs = 1"))
    with pytest.raises(LayoutError, match="'paired_dropoffs' must be true or false"):
        load_layout(side)
