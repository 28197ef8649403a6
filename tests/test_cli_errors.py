"""The CLI's one error boundary (issue 13): every input error is one line on stderr, exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from vah.cli import main


def _one_line_error(capsys, args: list[str]) -> str:
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, (args, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, (args, err)
    assert lines[0].startswith("vah: error: ") and "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        ([], "expected a command"),
        (["bogus"], "No such command 'bogus'"),
        (["run", "--bogus"], "--bogus"),
        (["run", "-n", "abc"], "'--robots' / '-n'"),
        (["run", "-n", "1.5"], "'--robots' / '-n'"),
        (["render"], "Missing argument"),
        (["demo", "-c", "none"], "--category"),
        (["layout"], "expected a command (show)"),
        (["run", "-s", "x"], "--seed"),
        (["animate", "t.json", "-o", "a.gif", "--fps", "fast"], "--fps"),
    ],
)
def test_usage_errors(capsys, args, needle):
    assert needle in _one_line_error(capsys, args)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "-n", "0"], "robots: Input should be greater than or equal to 1 (got 0)"),
        (["run", "-n", "-1"], "robots:"),
        (["run", "-n", "100000"], "robots: Input should be less than or equal to 1000"),
        (["run", "-s", "-1"], "seed:"),
        (["demo", "-n", "0"], "robots:"),
        (["run", "--replans", "some"], "replans:"),
    ],
)
def test_out_of_range_values_name_the_field(capsys, args, needle):
    assert needle in _one_line_error(capsys, args)


def test_help_still_exits_0(capsys):
    assert main(["--help"]) == 0
    assert "Usage" in capsys.readouterr().out


def test_usage_error_through_the_entry_point():
    # the installed entry point (not main(argv)) exits through sys.exit
    p = subprocess.run(
        [sys.executable, "-m", "vah", "run", "-n", "abc"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "'-n'" in p.stderr


def test_a_bug_keeps_its_traceback(monkeypatch):
    import vah.api

    def boom(*a, **k):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(vah.api, "run_methods", boom)
    with pytest.raises(ZeroDivisionError):
        main(["run", "-n", "3"])


def test_one_line_cuts_and_flattens():
    from vah.errors import one_line, short_repr

    assert one_line("a\nb\x00c\t d") == "a b c d"
    assert len(one_line("x" * 10_000)) <= 400
    big = 10**5000
    assert short_repr(big) == "<int>"


def test_sweep_settings_fail_before_the_first_repetition(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("robots = [100000]\nreps = 1\n")
    out = tmp_path / "res"
    line = _one_line_error(
        capsys, ["experiment", "--config", str(cfg), "--out", str(out), "--no-progress"]
    )
    assert "robots" in line and "1000" in line
    line = _one_line_error(
        capsys,
        [
            "experiment",
            "--layout",
            str(tmp_path / "none.map"),
            "--robots",
            "3",
            "--reps",
            "1",
            "--out",
            str(out),
            "--no-progress",
        ],
    )
    assert "none.map" in line
    assert not (out / "results.sqlite").exists()


def test_replans_option_reaches_the_trace(tmp_path):
    import json

    t = tmp_path / "t.json"
    assert (
        main(["run", "-n", "6", "-c", "high", "-m", "vah", "--replans", "local", "--trace", str(t)])
        == 0
    )
    assert json.loads(t.read_text())["replans"] == "local"
