"""Snapshot, animation and replay writers on small hand-made traces (issue 8)."""

from __future__ import annotations

import copy
import importlib
import json
import re
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from PIL import Image

from vah.cli import main
from vah.errors import ConfigError, TraceError
from vah.trace.io import write_trace
from vah.viz import animate, draw_frame, render_png, write_replay
from vah.viz.render import ROBOT_COLORS, claim_state, counters_at, plans_at

CP, HEADER = 16, 24  # render_png's documented geometry


def _walls(w: int, h: int) -> list[list[int]]:
    return [[x, y] for y in range(h) for x in range(w) if x in (0, w - 1) or y in (0, h - 1)]


def small_trace() -> dict:
    """A 9 x 7 room, two robots, a claim of two cells at t_H = 2 (one resolved at t = 4)."""
    w, h = 9, 7
    r0 = [[1, 1], [2, 1], [2, 2], [2, 3], [2, 4], [2, 4]]  # picks up at (2, 1), walks to (2, 4)
    r1 = [[7, 1], [6, 1], [6, 2], [6, 2], [6, 3], [6, 4]]
    claim = [[4, 3], [4, 4]]
    unresolved = [[], [], [[4, 3], [4, 4]], [[4, 3], [4, 4]], [[4, 4]], [[4, 4]]]
    steps = []
    for t in range(6):
        steps.append(
            {
                "t": t,
                "positions": [r0[t], r1[t]],
                "carrying": [t >= 1, False],
                "delivered": [t >= 5, False],
                "unresolved": unresolved[t],
                "roles": None,
                "standoffs": None,
                "events": [],
            }
        )
    steps[0]["plans"] = {"0": r0[:5], "1": [[7, 1], [6, 1], [5, 1], [5, 2]]}
    steps[2]["plans"] = {"1": r1[2:]}
    steps[2]["events"] = [{"type": "claim", "t": 2, "cells": 2, "clusters": 1}]
    steps[5]["events"] = [{"type": "delivered", "t": 5, "robot": 0}]
    return {
        "format": "vah-trace",
        "version": 1,
        "vah_version": "test",
        "layout": "room",
        "width": w,
        "height": h,
        "blocked": _walls(w, h) + [[4, 1]],
        "pickups": [[2, 1]],
        "dropoffs": [[2, 4], [6, 5], [7, 5]],
        "robots": [
            {"id": 0, "start": [1, 1], "pickup": [2, 1], "dropoff": [2, 4], "station": 0},
            {"id": 1, "start": [7, 1], "pickup": [2, 1], "dropoff": [6, 5], "station": 0},
        ],
        "rho": 1,
        "method": "naive",
        "category": "low",
        "seed": 0,
        "t_H": 2,
        "T_nom": 5,
        "claim": claim,
        "clusters": [{"id": 0, "cells": claim, "impact": 1}],
        "redraws": {},
        "claim_detail": {},
        "operator": {"name": "test", "template": "t", "message": "secret text"},
        "steps": steps,
        "status": "ok",
        "error": None,
        "counters": {},
        "metrics": {},
        "nominal_moves": [4, 4],
    }


def vah_like(trace: dict) -> dict:
    """The small trace with the fields only VAH methods fill."""
    tr = copy.deepcopy(trace)
    for s in tr["steps"]:
        if s["t"] >= 2:
            s["roles"] = ["Adapt", "Verify"]
            s["standoffs"] = [None, [5, 3]]
    tr["steps"][2]["events"] += [
        {"type": "E0", "t": 2, "robots": [1]},
        {"type": "verify", "t": 2, "call": 0, "event": "E0", "robots": [1]},
    ]
    tr["steps"][4]["events"].append({"type": "E2", "t": 4, "robots": [0, 1]})
    tr["verifier_calls"] = [
        {
            "t": 2,
            "event": "E0",
            "robots": [1],
            "module": "deterministic",
            "input": {},
            "answer": {
                "assignments": [
                    {"robot": 0, "role": "Adapt", "standoff": None, "watch": []},
                    {"robot": 1, "role": "Verify", "standoff": [5, 3], "watch": [[4, 3]]},
                ],
                "notes": ["one verifier suffices"],
            },
            "valid": True,
            "violations": [],
            "attempts": 1,
            "fallback": None,
        }
    ]
    tr["method"] = "vah"
    return tr


def pixel(
    img: np.ndarray, cell: list[int] | tuple[int, int], dx: float = 0.5, dy: float = 0.5
) -> np.ndarray:
    """The RGB pixel at fraction (dx, dy) of a cell, per render_png's geometry."""
    x, y = cell
    return img[HEADER + int((y + dy) * CP), int((x + dx) * CP), :3].astype(int)


def rgb(hex_color: str) -> np.ndarray:
    return (np.array(matplotlib.colors.to_rgb(hex_color)) * 255).round().astype(int)


def close(a: np.ndarray, b: np.ndarray, tol: int = 30) -> bool:
    return bool(np.abs(a - b).max() <= tol)


def png(trace: dict, t: int, tmp_path: Path, **layers: bool) -> np.ndarray:
    out = render_png(trace, t, tmp_path / f"f{t}.png", cell_px=CP, header_px=HEADER, **layers)
    return np.asarray(Image.open(out).convert("RGB"))


def test_png_size_matches_grid(tmp_path: Path) -> None:
    tr = small_trace()
    img = png(tr, 0, tmp_path)
    assert img.shape == (7 * CP + HEADER, 9 * CP, 3)
    out = render_png(tr, 0, tmp_path / "big.png", cell_px=10, header_px=30)
    assert Image.open(out).size == (9 * 10, 7 * 10 + 30)


def test_robots_drawn_at_their_cells(tmp_path: Path) -> None:
    tr = small_trace()

    def disc(img, cell):
        x, y = cell
        return img[HEADER + y * CP + 3 : HEADER + (y + 1) * CP - 3, x * CP + 3 : (x + 1) * CP - 3]

    for t in (0, 3):
        img = png(tr, t, tmp_path, paths=False, sensing=False)
        # Robot 1's disc shows its colour around its id (white strokes)
        d = disc(img, tr["steps"][t]["positions"][1])
        assert any(close(p, rgb(ROBOT_COLORS[1])) for p in d.reshape(-1, 3))
        # the id: lighter strokes on the colour (min channel 14)
        assert (d.min(axis=2) > 50).sum() >= 3
        if t == 3:
            # its start cell is empty after it left
            assert close(pixel(img, [7, 1]), np.array([255, 255, 255]), 5)
    # A carrying robot shows a gold dot (the pickup colour) at its lower left, and its id
    from vah.viz.render import PICKUP_COLOR

    img = png(tr, 3, tmp_path, paths=False, sensing=False)
    x, y = tr["steps"][3]["positions"][0]
    dot = img[HEADER + int((y + 0.8) * CP), int((x + 0.2) * CP)]
    assert close(dot, rgb(PICKUP_COLOR), 40)
    assert any(close(p, rgb(ROBOT_COLORS[0])) for p in disc(img, (x, y)).reshape(-1, 3))
    img0 = png(tr, 0, tmp_path, paths=False, sensing=False)  # not carrying yet: no dot
    x0, y0 = tr["steps"][0]["positions"][0]
    assert not close(
        img0[HEADER + int((y0 + 0.8) * CP), int((x0 + 0.2) * CP)], rgb(PICKUP_COLOR), 40
    )


def test_claim_crosses_before_during_after(tmp_path: Path) -> None:
    tr = small_trace()
    red = np.array([214, 39, 40])
    before = png(tr, 1, tmp_path, paths=False, sensing=False)
    assert close(pixel(before, [4, 3]), np.array([255, 255, 255]), 5)  # nothing claimed before t_H
    during = png(tr, 3, tmp_path, paths=False, sensing=False)
    assert close(pixel(during, [4, 3]), red, 40) and close(pixel(during, [4, 4]), red, 40)
    after = png(tr, 4, tmp_path, paths=False, sensing=False)
    assert close(pixel(after, [4, 4]), red, 40)  # still unresolved
    faded = pixel(after, [4, 3])
    # resolved: pale red
    assert not close(faded, red, 60) and faded[1] > 150 and faded[0] > faded[2]


def test_static_layers(tmp_path: Path) -> None:
    tr = small_trace()
    img = png(tr, 0, tmp_path, paths=False, sensing=False)
    assert close(pixel(img, [4, 1]), rgb("#8d8d8d"), 5)  # an inner shelf
    assert close(pixel(img, [0, 3]), rgb("#3a3a3a"), 5)  # a border wall
    # pickup S0 (robot 0 is not on it at t=0)
    assert close(pixel(img, [2, 1], 0.25, 0.5), rgb("#f2c14e"), 12)
    # Robot 1's drop-off in its colour (faded), a foreign drop-off only outlined.
    own = pixel(img, [6, 5])
    assert own.tolist() != [255, 255, 255] and close(own, rgb(ROBOT_COLORS[1]), 140)
    assert close(pixel(img, [7, 5]), np.array([255, 255, 255]), 5)


def test_paths_and_sensing_layers(tmp_path: Path) -> None:
    tr = small_trace()
    plain = png(tr, 0, tmp_path, paths=False, sensing=False)
    full = png(tr, 0, tmp_path)
    # Robot 1's plan at t = 0 runs through (5, 1): drawn only with paths on.
    assert close(plain[HEADER + int(1.5 * CP), int(5.5 * CP)], np.array([255, 255, 255]), 5)
    assert close(full[HEADER + int(1.5 * CP), int(5.5 * CP)], rgb(ROBOT_COLORS[1]), 90)
    assert (plain != full).any()


def test_plans_at_uses_latest_entry() -> None:
    tr = small_trace()
    plans = plans_at(tr, 3)
    assert plans[0] == tr["steps"][0]["plans"]["0"][3:]
    assert plans[1] == tr["steps"][2]["plans"]["1"][1:]
    assert plans_at(tr, 1)[1] == [[6, 1], [5, 1], [5, 2]]


def test_claim_state_and_counters() -> None:
    tr = small_trace()
    assert claim_state(tr, 1) == ([], [])
    assert claim_state(tr, 4) == ([(4, 4)], [(4, 3)])
    c = counters_at(tr, 5)
    # Moves after t_H = 2: r0 moves at 3, 4 and stays at 5; r1 moves at 4 and 5.
    assert c == {"soc": 4, "coverage": 0.5, "unresolved": 1}
    assert counters_at(tr, 2)["soc"] == 0


def test_draw_frame_roles_and_standoffs() -> None:
    import matplotlib.pyplot as plt

    tr = vah_like(small_trace())
    fig, ax = plt.subplots()
    try:
        draw_frame(ax, tr, 3)
        texts = [t.get_text() for t in ax.texts]
        assert "V" in texts and "A" in texts and "S0" in texts
        assert "vah" in ax.get_title()
        ax.clear()
        draw_frame(ax, tr, 1)  # before the roles: none drawn
        assert "V" not in [t.get_text() for t in ax.texts]
    finally:
        plt.close(fig)


def test_bad_step_and_bad_trace(tmp_path: Path) -> None:
    tr = small_trace()
    with pytest.raises(ConfigError, match="0..5"):
        render_png(tr, 6, tmp_path / "x.png")
    bad = small_trace()
    bad["steps"][3]["positions"] = [[1, 1]]
    with pytest.raises(TraceError, match=r"steps\[3\]\.positions"):
        render_png(bad, 0, tmp_path / "x.png")
    with pytest.raises(ConfigError, match="png"):
        render_png(tr, 0, tmp_path / "x.jpg")


def test_animate_gif_has_every_step(tmp_path: Path) -> None:
    tr = small_trace()
    out = animate(tr, tmp_path / "run.gif", fps=10)
    im = Image.open(out)
    assert im.format == "GIF" and im.n_frames == len(tr["steps"])
    frames = []
    for k in (0, im.n_frames - 1):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB")))
    assert (frames[0] != frames[1]).any()  # the robots moved
    out2 = animate(tr, tmp_path / "every.gif", step_every=2)
    assert Image.open(out2).n_frames == 4  # steps 0, 2, 4 and the last one


def test_animate_mp4_needs_ffmpeg(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The package binds the function over the submodule's name, so fetch the module itself.
    mod = importlib.import_module("vah.viz.animate")
    monkeypatch.setattr(mod.shutil, "which", lambda name: None)
    with pytest.raises(ConfigError, match="ffmpeg"):
        animate(small_trace(), tmp_path / "run.mp4")
    assert not (tmp_path / "run.mp4").exists()
    with pytest.raises(ConfigError, match=r"\.gif or \.mp4"):
        animate(small_trace(), tmp_path / "run.avi")


def _page_data(html: str) -> dict:
    m = re.search(r'<script type="application/json" id="vah-data">(.*?)</script>', html, re.S)
    assert m, "no embedded trace data"
    return json.loads(m.group(1))


def test_replay_is_self_contained(tmp_path: Path) -> None:
    tr = small_trace()
    tr["method"] = "evil</script><script>alert(1)</script>"
    out = write_replay([tr], tmp_path / "sub" / "r.html")
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    # No fetches: every URL-ish string is the SVG namespace or a data: URI.
    urls = set(re.findall(r"[a-z]+://[^\"' )]+", text))
    assert urls <= {"http://www.w3.org/2000/svg"}, urls
    assert not re.search(r"<script[^>]+src=|<link[^>]+stylesheet|@import|url\(", text)
    # the data block and the program; the method name is escaped
    assert text.count("</script>") == 2
    data = _page_data(text)
    (page,) = data["traces"]
    assert page["method"] == tr["method"]
    assert [s["positions"] for s in page["steps"]] == [s["positions"] for s in tr["steps"]]
    assert "secret text" not in text  # the operator's incoming message stays out


def test_replay_side_by_side_checks(tmp_path: Path) -> None:
    a, b = small_trace(), vah_like(small_trace())
    out = write_replay([a, b], tmp_path / "two.html", names=["a.json", "b.json"])
    data = _page_data(out.read_text(encoding="utf-8"))
    assert [t["name"] for t in data["traces"]] == ["a.json", "b.json"]
    assert data["traces"][1]["verifier_calls"][0]["answer"]["assignments"][1]["role"] == "Verify"
    assert data["notes"] == []
    c = small_trace()
    c["seed"] = 7
    assert "seed" in _page_data(write_replay([a, c], tmp_path / "n.html").read_text())["notes"][0]
    wide = small_trace()
    wide["blocked"] = wide["blocked"][:-1]
    with pytest.raises(TraceError, match=r"b\.json.*a\.json.*'blocked'"):
        write_replay([a, wide], tmp_path / "bad.html", names=["a.json", "b.json"])
    assert not (tmp_path / "bad.html").exists()
    more = small_trace()
    for s in more["steps"]:
        s["positions"] = s["positions"] + [[3, 3]]
        s["carrying"] = s["carrying"] + [False]
        s["delivered"] = s["delivered"] + [False]
    more["robots"] = more["robots"] + [dict(more["robots"][0], id=2)]
    with pytest.raises(TraceError, match="robots"):
        write_replay([a, more], tmp_path / "bad.html")
    with pytest.raises(ConfigError):
        write_replay([], tmp_path / "bad.html")


def test_cli_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    tr = small_trace()
    a = tmp_path / "a.json"
    write_trace(tr, a)
    b = tmp_path / "b.json"
    write_trace(vah_like(tr), b)
    from vah.viz.render import legend_band_px

    assert main(["render", str(a), "--at", "3", "--out", str(tmp_path / "f.png")]) == 0
    band = legend_band_px(tr, CP)
    # legend below
    assert band > 0 and Image.open(tmp_path / "f.png").size == (
        9 * CP,
        7 * CP + HEADER + band,
    )
    assert (
        main(["render", str(a), "--at", "3", "--no-legend", "--out", str(tmp_path / "f.png")]) == 0
    )
    assert Image.open(tmp_path / "f.png").size == (9 * CP, 7 * CP + HEADER)
    assert main(["animate", str(a), "--out", str(tmp_path / "f.gif")]) == 0
    assert Image.open(tmp_path / "f.gif").n_frames == 6
    assert main(["replay", str(a), str(b), "--out", str(tmp_path / "r.html")]) == 0
    assert len(_page_data((tmp_path / "r.html").read_text())["traces"]) == 2
    capsys.readouterr()
    assert main(["render", str(a), "--at", "99", "--out", str(tmp_path / "g.png")]) == 2
    assert "0..5" in capsys.readouterr().err
    assert main(["render", str(a), "--at", "soon", "--out", str(tmp_path / "g.png")]) == 2
    assert "'t_H' or 'end'" in capsys.readouterr().err
    assert main(["render", str(a), "--at", "t_H", "--out", str(tmp_path / "h.png")]) == 0
    assert "step 2 of" in capsys.readouterr().out
    assert main(["render", str(a), "--at", "end", "--out", str(tmp_path / "h.png")]) == 0
    assert "step 5 of" in capsys.readouterr().out
    assert (
        main(
            [
                "render",
                str(tmp_path / "missing.json"),
                "--at",
                "0",
                "--out",
                str(tmp_path / "g.png"),
            ]
        )
        == 2
    )
    assert "missing.json" in capsys.readouterr().err
    other = small_trace()
    other["width"] = 10
    c = tmp_path / "c.json"
    write_trace(other, c)
    assert main(["replay", str(a), str(c), "--out", str(tmp_path / "bad.html")]) == 2
    err = capsys.readouterr().err
    assert "c.json" in err and "a.json" in err and "'width'" in err
    assert not (tmp_path / "g.png").exists() and not (tmp_path / "bad.html").exists()


def test_run_writes_replay(tmp_path: Path) -> None:
    out = tmp_path / "run.html"
    trace = tmp_path / "run.json"
    assert (
        main(
            [
                "run",
                "-n",
                "4",
                "-c",
                "low",
                "-m",
                "naive",
                "--seed",
                "1",
                "--json",
                "--trace",
                str(trace),
                "--replay",
                str(out),
            ]
        )
        == 0
    )
    (page,) = _page_data(out.read_text(encoding="utf-8"))["traces"]
    steps = json.loads(trace.read_text())["steps"]
    assert page["method"] == "naive" and len(page["robots"]) == 4
    assert [s["positions"] for s in page["steps"]] == [s["positions"] for s in steps]


@pytest.mark.parametrize(
    ("where", "value", "field"),
    [
        ("plans", {"9": [[1, 1]]}, r"steps\[1\]\.plans"),
        ("plans", {"0": [[1, 1], "x"]}, r"steps\[1\]\.plans\[0\]\[1\]"),
        ("events", [{"t": 1}], r"steps\[1\]\.events"),
        ("unresolved", [[1]], r"steps\[1\]\.unresolved\[0\]"),
    ],
)
def test_malformed_steps_name_the_field(
    tmp_path: Path, where: str, value: object, field: str
) -> None:
    tr = small_trace()
    tr["steps"][1][where] = value
    with pytest.raises(TraceError, match=field):
        write_replay([tr], tmp_path / "r.html", names=["bad.json"])
    with pytest.raises(TraceError, match="bad.json"):
        write_replay([tr], tmp_path / "r.html", names=["bad.json"])
    assert not (tmp_path / "r.html").exists()


def test_animate_mp4_with_ffmpeg(tmp_path: Path) -> None:
    """With ffmpeg (CI installs it) the animation is an MP4 with one frame per step."""
    import os
    import shutil
    import subprocess

    if shutil.which("ffmpeg") is None or shutil.which("ffprobe") is None:
        if os.environ.get("CI"):  # CI installs ffmpeg: its absence there is a failure
            pytest.fail("ffmpeg is not installed")
        pytest.skip("ffmpeg is not installed (apt-get install -y ffmpeg)")
    tr = small_trace()
    out = animate(tr, tmp_path / "run.mp4")
    probe = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-count_frames",
            "-show_entries",
            "stream=nb_read_frames,codec_name",
            "-of",
            "csv=p=0",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    codec, frames = probe.split(",")
    assert codec in ("h264", "mpeg4", "libx264") or codec
    assert int(frames) == len(tr["steps"])


def test_legend_names_every_glyph_and_role() -> None:
    from vah.viz.render import ROLE_ABBREV, legend_handles

    tr = vah_like(small_trace())
    tr["steps"][4]["roles"] = ["Resume", "Rest"]
    labels = [h.get_label() for h in legend_handles(tr)]
    for word in (
        "wall",
        "shelf",
        "pickup station",
        "drop-off",
        "robot i",
        "carrying",
        "planned path",
        "sensing square",
        "claimed cell, unresolved",
        "claimed cell, observed",
        "stand-off",
    ):
        assert any(word in lab for lab in labels), word
    assert "Rs = Resume: goes on after verification" in labels and any(
        lab.startswith("R = Rest") for lab in labels
    )
    assert len(set(ROLE_ABBREV.values())) == len(ROLE_ABBREV)  # no letter means two roles


def test_replay_derives_routes_verifications_and_series() -> None:
    from vah import api
    from vah.viz.replay import cascade_series, cluster_verifications, route_changes

    tr = small_trace()
    t_h = tr["t_H"]
    # hand-made: at t_H robot 0 gets a plan equal to the rest of its old one (not a change), robot 1
    # a new one
    old0 = tr["steps"][0]["plans"]["0"]
    tr["steps"][t_h]["plans"] = {"0": old0[t_h:] + [old0[-1]], "1": [[6, 1], [6, 2], [6, 3]]}
    assert route_changes(tr)[0] == (t_h, [1])
    ver = cluster_verifications(tr)
    assert all(t >= t_h for t, *_ in ver)
    # at t no cell of q is unresolved, one step earlier some was (or t = t_H)
    for (
        t,
        q,
        _,
        _,
    ) in ver:
        cells = {tuple(c) for c in next(c for c in tr["clusters"] if c["id"] == q)["cells"]}
        assert not cells & {tuple(c) for c in tr["steps"][t]["unresolved"]}
        assert t == t_h or cells & {tuple(c) for c in tr["steps"][t - 1]["unresolved"]}
    # on real runs the excess series ends at D_m, and coverage at the run's coverage series' last
    # value
    cfg = api.RunConfig(robots=6, seed=3, method="naive", category="low")
    for r in api.run_methods(cfg, ["naive", "vah", "nominal"]):
        s = cascade_series(r.trace)
        assert s["excess"][r.metrics["T_M"]] == r.metrics["excess"]
        assert s["unresolved"] == [len(st["unresolved"]) for st in r.trace["steps"]]
        assert all(v is None for v in s["coverage"][: r.trace["t_H"]])
    assert route_changes(next(r for r in api.run_methods(cfg, ["nominal"])).trace) == []


def with_later_claim(trace: dict) -> dict:
    """The small trace with (4, 3) real from t_H and a later claim of (5, 5) at t = 4, real."""
    tr = copy.deepcopy(trace)
    tr["real"] = [[4, 3]]
    tr["claims"], tr["claim_every"] = 2, 2
    tr["injections"] = [
        {"t": 2, "cells": tr["claim"], "real": [[4, 3]], "clusters": tr["clusters"]},
        {
            "t": 4,
            "cells": [[5, 5]],
            "real": [[5, 5]],
            "clusters": [{"id": 1, "cells": [[5, 5]], "impact": 0}],
        },
    ]
    for s in tr["steps"][4:]:
        s["unresolved"] = s["unresolved"] + [[5, 5]]
    return tr


def test_real_cells_and_later_claims_drawn(tmp_path: Path) -> None:
    from vah.viz.render import REAL_COLOR, claimed_by, legend_handles

    tr = with_later_claim(small_trace())
    dark = rgb(REAL_COLOR)
    at3 = png(tr, 3, tmp_path, paths=False, sensing=False)
    assert close(pixel(at3, [4, 3]), dark, 30)  # a real cell: the dark square, not the red cross
    assert not close(pixel(at3, [4, 4]), dark, 60)  # a false claimed cell keeps its cross
    # the later claim is not made yet
    assert close(pixel(at3, [5, 5]), np.array([255, 255, 255]), 5)
    at4 = png(tr, 4, tmp_path, paths=False, sensing=False)
    assert close(pixel(at4, [5, 5]), dark, 30)
    assert claimed_by(tr, 3) == [(4, 3), (4, 4)] and claimed_by(tr, 4) == [(4, 3), (4, 4), (5, 5)]
    # (4, 4) and (5, 5) unresolved of 3
    assert counters_at(tr, 4)["coverage"] == pytest.approx(1 - 2 / 3)
    labels = [h.get_label() for h in legend_handles(tr)]
    assert "claimed cell that is a real obstacle" in labels
    assert "claimed cell that is a real obstacle" not in [
        h.get_label() for h in legend_handles(small_trace())
    ]


def test_replay_keeps_real_cells_and_injections(tmp_path: Path) -> None:
    tr = with_later_claim(small_trace())
    html = write_replay([tr], tmp_path / "r.html").read_text()
    assert "legend-real" in html and '"injections"' in html and '"real"' in html
