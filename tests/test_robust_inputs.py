"""Hostile inputs (issue 13), each defect of the issue pinned: one line, exit 2, no harm."""

from __future__ import annotations

import copy
import json
import os
import stat
from pathlib import Path

import pytest

from vah.cli import main
from vah.errors import ConfigError, LayoutError, TraceError
from vah.files import atomic_path, loads_json, read_text, write_text_atomic
from vah.trace.io import dumps, load_trace


def _err(capsys, args: list[str]) -> str:
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    assert code == 2, (args, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vah: error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.fixture(scope="module")
def trace_data() -> dict:
    from vah import api

    res = api.run_methods(api.RunConfig(robots=3, seed=1, category="low", method="vah"), ["vah"])[0]
    return json.loads(dumps(res.trace))


# -- maps, side files, configs -------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("type octile\nheight ²\nwidth 3\nmap\n...\n", "header 'height'"),
        ("type octile\nheight " + "9" * 5000 + "\nwidth 3\nmap\n...\n", "header 'height'"),
        ("type octile\nheight 1500\nwidth 1500\nmap\n", "over the limit"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..x\n", "unknown character"),
    ],
)
def test_bad_maps(capsys, tmp_path, text, needle):
    p = tmp_path / "m.map"
    p.write_text(text)
    assert needle in _err(capsys, ["layout", "show", p])


def test_big_valid_map_is_refused_fast_by_the_cell_limit(capsys, tmp_path):
    p = tmp_path / "big.map"
    p.write_text("type octile\nheight 1500\nwidth 1500\nmap\n" + ("." * 1500 + "\n") * 1500)
    assert "VAH_MAX_MAP_CELLS" in _err(capsys, ["layout", "show", p])


def test_cell_limit_can_be_raised_and_lowered(capsys, tmp_path, monkeypatch):
    p = tmp_path / "m.map"
    p.write_text("type octile\nheight 2\nwidth 3\nmap\n...\n...\n")
    monkeypatch.setenv("VAH_MAX_MAP_CELLS", "5")
    assert "over the limit of 5" in _err(capsys, ["layout", "show", p])
    monkeypatch.setenv("VAH_MAX_MAP_CELLS", "lots")
    assert "VAH_MAX_MAP_CELLS" in _err(capsys, ["layout", "show", p])


@pytest.mark.parametrize("kind", ["fifo", "dir", "devzero", "binary", "missing"])
def test_non_regular_or_unreadable_files(capsys, tmp_path, kind):
    if kind == "fifo":
        p = tmp_path / "f.map"
        os.mkfifo(p)
    elif kind == "dir":
        p = tmp_path / "d.toml"
        p.mkdir()
    elif kind == "devzero":
        p = Path("/dev/zero")
    elif kind == "binary":
        p = tmp_path / "b.toml"
        p.write_bytes(b"\xff\xfe\x00pickups")
    else:
        p = tmp_path / "none.toml"
    for args in (
        ["layout", "show", p],
        ["experiment", "--config", p],
        ["render", p, "--at", "0", "-o", tmp_path / "a.png"],
    ):
        _err(capsys, args)


def test_deep_and_huge_side_files_and_configs(capsys, tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text("pickups = " + "[" * 2000 + "]" * 2000 + "\n")
    assert "nested" in _err(capsys, ["layout", "show", deep])
    assert "nested" in _err(capsys, ["experiment", "--config", deep])
    big = tmp_path / "big.toml"
    big.write_text("robots = [" + "9" * 5000 + "]\n")
    assert "big.toml" in _err(capsys, ["experiment", "--config", big])


def test_file_byte_limit(tmp_path, monkeypatch):
    p = tmp_path / "x.toml"
    p.write_text("a = 1\n" * 100)
    monkeypatch.setenv("VAH_MAX_FILE_BYTES", "50")
    with pytest.raises(LayoutError, match="over the limit of 50"):
        read_text(p, "side file", LayoutError)


# -- traces ----------------------------------------------------------------------------------


def _mutants(tr: dict) -> list[tuple[str, object]]:
    """(description, mutated trace or raw text) pairs, each one hostile."""
    out: list[tuple[str, object]] = []

    def mut(desc, f):
        t = copy.deepcopy(tr)
        f(t)
        out.append((desc, t))

    mut("width 1e20", lambda t: t.update(width=10**20))
    mut("width float", lambda t: t.update(width=1e5))
    mut("height 1e5", lambda t: t.update(height=100_000, width=100_000))
    mut("position 1e18", lambda t: t["steps"][1]["positions"][0].__setitem__(0, 10**18))
    mut("position float", lambda t: t["steps"][1]["positions"][0].__setitem__(0, 1.5))
    mut("roles wrong type", lambda t: t["steps"][1].update(roles=[7] * len(t["robots"])))
    mut("roles not a list", lambda t: t["steps"][1].update(roles="Hold"))
    mut("standoffs wrong type", lambda t: t["steps"][1].update(standoffs=["x"] * len(t["robots"])))
    mut("plans key ²", lambda t: t["steps"][0].update(plans={"²": [[1, 1]]}))
    mut("plans key big", lambda t: t["steps"][0].update(plans={"9" * 5000: [[1, 1]]}))
    mut("station string", lambda t: t["robots"][0].update(station="x"))
    mut("t_H past the end", lambda t: t.update(t_H=10**9))
    mut("steps not a list", lambda t: t.update(steps={}))
    mut("robots empty", lambda t: t.update(robots=[]))
    mut("metrics a list", lambda t: t.update(metrics=[1]))
    mut("rho huge", lambda t: t.update(rho=10**18))
    mut("events no type", lambda t: t["steps"][0].update(events=[{"t": 0}]))
    text = dumps(tr)
    out.append(("NaN metric", text.replace('"metrics":{', '"metrics":{"x":NaN,', 1)))
    out.append(("Infinity metric", text.replace('"metrics":{', '"metrics":{"x":Infinity,', 1)))
    out.append(("1e400 metric", text.replace('"metrics":{', '"metrics":{"x":1e400,', 1)))
    out.append(("5000-digit int", text.replace('"seed":', '"seed":' + "9" * 5000 + ',"s2":', 1)))
    out.append(
        ("nested 100000", '{"format":"vah-trace","x":' + "[" * 100_000 + "]" * 100_000 + "}")
    )
    out.append(("binary", "\udcff"))
    out.append(("not an object", "[1, 2]"))
    out.append(("empty", ""))
    return out


def test_hostile_traces_fail_with_one_line_in_every_reader(capsys, tmp_path, trace_data):
    for k, (desc, tr) in enumerate(_mutants(trace_data)):
        p = tmp_path / f"m{k}.json"
        if isinstance(tr, str):
            p.write_bytes(tr.encode("utf-8", "surrogateescape"))
        else:
            p.write_text(dumps(tr))
        with pytest.raises(TraceError):
            load_trace(p)
        for args in (
            ["render", p, "--at", "end", "-o", tmp_path / "a.png"],
            ["animate", p, "-o", tmp_path / "a.gif"],
            ["replay", p, "-o", tmp_path / "r.html"],
        ):
            line = _err(capsys, args)
            assert p.name in line, (desc, line)
    assert not list(tmp_path.glob("a.*")) and not (tmp_path / "r.html").exists()


def test_the_valid_trace_still_loads(tmp_path, trace_data):
    p = tmp_path / "t.json"
    p.write_text(dumps(trace_data))
    assert load_trace(p)["method"] == "vah"


def test_trace_step_limit(tmp_path, trace_data, monkeypatch):
    p = tmp_path / "t.json"
    p.write_text(dumps(trace_data))
    monkeypatch.setenv("VAH_MAX_TRACE_STEPS", "3")
    with pytest.raises(TraceError, match="VAH_MAX_TRACE_STEPS"):
        load_trace(p)


def test_json_depth_limit():
    assert loads_json("[[[1]]]", "x", max_depth=3) == [[[1]]]
    with pytest.raises(ConfigError, match="nested 4 deep"):
        loads_json("[[[[1]]]]", "x", max_depth=3)


# -- arguments ---------------------------------------------------------------------------------


def test_render_and_animate_arguments(capsys, tmp_path, trace_data):
    p = tmp_path / "t.json"
    p.write_text(dumps(trace_data))
    png = tmp_path / "a.png"
    for px in ("0", "-1", "100000"):
        assert "--cell-px" in _err(capsys, ["render", p, "--at", "0", "-o", png, "--cell-px", px])
    assert "--cell-px" in _err(capsys, ["render", p, "--at", "0", "-o", png, "--cell-px", "250"])
    for fps in ("nan", "inf", "-1", "0"):
        assert "fps" in _err(capsys, ["animate", p, "-o", tmp_path / "a.gif", "--fps", fps])
    assert "--every" in _err(capsys, ["animate", p, "-o", tmp_path / "a.gif", "--max-frames", "2"])
    assert "--at" in _err(capsys, ["render", p, "--at", "²", "-o", png])
    assert "is a directory" in _err(capsys, ["replay", p, "-o", tmp_path])
    assert not png.exists()


def test_output_paths(capsys, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    assert "not a folder" in _err(capsys, ["demo", "-n", "3", "--out", f])
    assert "Not a directory" in _err(capsys, ["run", "-n", "3", "--trace", f / "t.json"])
    assert "not a folder" in _err(
        capsys,
        [
            "experiment",
            "--robots",
            "3",
            "--reps",
            "1",
            "--methods",
            "nominal",
            "--categories",
            "low",
            "--out",
            f,
            "--no-progress",
        ],
    )
    assert f.read_text() == "x"


# -- writes ----------------------------------------------------------------------------------


def test_atomic_write_refuses_devices_and_follows_symlinks(capsys, tmp_path):
    assert "character device" in _err(capsys, ["run", "-n", "3", "--trace", "/dev/null"])
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="FIFO"):
        write_text_atomic(fifo, "x")
    target = tmp_path / "real.json"
    target.write_text("old")
    os.chmod(target, 0o640)
    link = tmp_path / "link.json"
    link.symlink_to(target.name)
    assert main(["run", "-n", "3", "--trace", str(link)]) == 0
    assert link.is_symlink() and json.loads(target.read_text())["format"] == "vah-trace"
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o640  # an existing file keeps its mode


def test_a_failed_write_leaves_nothing(tmp_path):
    p = tmp_path / "out.txt"
    p.write_text("before")
    with pytest.raises(RuntimeError), atomic_path(p) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed mid-write")
    assert p.read_text() == "before" and sorted(x.name for x in tmp_path.iterdir()) == ["out.txt"]


# -- sweeps ------------------------------------------------------------------------------------


def test_resume_on_an_empty_folder_says_so(capsys, tmp_path):
    out = tmp_path / "new"
    assert (
        main(
            [
                "experiment",
                "--robots",
                "3",
                "--reps",
                "1",
                "--methods",
                "nominal",
                "--categories",
                "low",
                "--out",
                str(out),
                "--resume",
                "--no-progress",
                "--no-report",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    assert "holds no stored sweep yet" in " ".join(capsys.readouterr().err.split())


@pytest.mark.parametrize("kind", ["fifo", "binary", "dir"])
def test_hostile_scenario_files(capsys, tmp_path, maps_dir, kind):
    scen = tmp_path / "x.scen"
    if kind == "fifo":
        os.mkfifo(scen)
    elif kind == "dir":
        scen.mkdir()
    else:
        scen.write_bytes(b"version 1\n\xff\xfe 0\tmap\n")
    line = _err(
        capsys,
        ["run", "-n", "3", "--layout", maps_dir / "warehouse-10-20-10-2-1.map", "--scen", scen],
    )
    assert "x.scen" in line


def test_largest_component_matches_the_per_component_bfs():
    """The one-pass labelling picks the same component as the old BFS-per-component loop
    (the generated stations, hence every number on a bare .map, stay the same)."""
    import random

    from vah.world.grid import Grid
    from vah.world.layout import _largest_component

    def old(grid: Grid) -> set[int]:
        best: set[int] = set()
        left = set(grid.free_ids())
        while left:
            comp = grid.component(min(left))
            left -= comp
            if len(comp) > len(best):
                best = comp
        return best

    rng = random.Random(13)
    for _ in range(200):
        w, h = rng.randint(1, 12), rng.randint(1, 12)
        p = rng.random()
        g = Grid(w, h, [rng.random() < p for _ in range(w * h)])
        assert _largest_component(g, g.free_ids()) == old(g)


def test_a_side_file_of_many_stations_loads(tmp_path):
    """20,000 stations: the file:line lookup runs only for an error (it was one scan of the
    whole file per station: minutes here)."""
    from vah.world import load_layout

    n = 300
    (tmp_path / "open.map").write_text(
        f"type octile\nheight {n}\nwidth {n}\nmap\n" + ("." * n + "\n") * n
    )
    cells = [(x, y) for y in range(2, n - 2) for x in range(2, n - 2)]

    def listing(cs):
        return "[" + ",\n".join(f"[{x}, {y}]" for x, y in cs) + "]"

    side = tmp_path / "open.toml"
    side.write_text(
        f'map = "open.map"\npickups = [[0, 0], [1, 0]]\ndropoffs = {listing(cells[:10000])}\n'
        f"starts = {listing(cells[10000:20000])}\n"
    )
    lay = load_layout(side)
    assert len(lay.starts) == 10000 and len(lay.dropoffs) == 10000
    side.write_text(side.read_text().replace("[5, 40]", "[5, 400]"))
    with pytest.raises(LayoutError, match=r"open.toml:\d+: .*outside"):
        load_layout(side)


def test_a_damaged_results_store_is_one_line(capsys, tmp_path):
    import sqlite3

    out = tmp_path / "res"
    sweep = [
        "experiment",
        "--robots",
        "3",
        "--reps",
        "1",
        "--methods",
        "nominal",
        "--categories",
        "low",
        "--out",
        out,
        "--no-progress",
        "--workers",
        "1",
    ]
    assert main([str(a) for a in [*sweep, "--no-report"]]) == 0
    capsys.readouterr()
    con = sqlite3.connect(out / "results.sqlite")
    con.execute("UPDATE runs SET metrics = '[1'")
    con.commit()
    con.close()
    assert "damaged" in _err(capsys, ["report", out])
    con = sqlite3.connect(out / "results.sqlite")
    con.execute("UPDATE meta SET value = 'garbage' WHERE key = 'identity'")
    con.commit()
    con.close()
    assert main([str(a) for a in [*sweep, "--resume"]]) == 2  # after its "sweep: ..." line
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        err[-1].startswith("vah: error: ")
        and "damaged" in err[-1]
        and "Traceback" not in "".join(err)
    )
