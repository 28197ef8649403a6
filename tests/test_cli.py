"""The CLI end to end, and the README's Python example."""

from __future__ import annotations

import gc
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from vah.cli import main
from vah.trace import load_trace, validate_trace

ROOT = Path(__file__).resolve().parent.parent


def test_run_nominal_summary(capsys):
    assert main(["run", "--robots", "6", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "nominal" in out and "SOC" in out


def test_run_json_and_trace(tmp_path, capsys):
    tr = tmp_path / "t.json"
    assert (
        main(["run", "-c", "low", "-m", "vah", "-n", "6", "-s", "2", "--json", "--trace", str(tr)])
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "ok" and data["metrics"]["soc"] >= data["nominal"]["soc"] - 1000
    t = load_trace(tr)
    assert t["format"] == "vah-trace" and t["method"] == "vah" and t["t_H"] == data["t_H"]
    assert validate_trace(t) == []
    assert set(t["metrics"]) >= {"soc", "soc_tv", "makespan", "coverage", "T_M", "T_V", "moves"}


def test_same_command_twice_is_byte_identical(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for p in (a, b):
        assert (
            main(["run", "-c", "mixed", "-m", "rule-vah", "-n", "9", "-s", "4", "--trace", str(p)])
            == 0
        )
    assert a.read_bytes() == b.read_bytes()


def test_process_entry_freezes_the_heap_before_it_exits(monkeypatch, capsys):
    """`vah` as its own process (argv None) freezes the GC's objects, so the interpreter's
    last collection walks none; a caller's main([...]) returns and freezes nothing."""
    frozen: list[int] = []
    monkeypatch.setattr(gc, "freeze", lambda: frozen.append(1))
    assert main(["methods"]) == 0 and frozen == []
    monkeypatch.setattr(sys, "argv", ["vah", "methods"])
    with pytest.raises(SystemExit) as ex:
        main()
    assert ex.value.code == 0 and frozen == [1]
    assert "vah" in capsys.readouterr().out


def test_kill_under_naive_is_reported_not_crashed(capsys):
    assert main(["run", "-c", "kill", "-m", "naive", "-n", "6"]) == 0
    assert "infeasible" in capsys.readouterr().out


def test_errors_exit_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.map"
    bad.write_text("type octile\nheight 2\nwidth 3\nmap\n...\n..\n")
    for args, needle in (
        (["run", "--layout", str(bad)], "ragged"),
        (["run", "-m", "vha", "-c", "low"], "did you mean 'vah'"),
        (["run", "-m", "vah"], "needs a claim"),
        (["run", "-c", "lo", "-m", "naive"], "did you mean 'low'"),
    ):
        p = subprocess.run([sys.executable, "-m", "vah", *args], capture_output=True, text=True)
        assert p.returncode == 2, (args, p.stderr)
        assert needle in p.stderr and "Traceback" not in p.stderr


def test_layout_show_and_generated_stations(tmp_path, maps_dir, capsys):
    assert main(["layout", "show"]) == 0
    out = capsys.readouterr().out
    assert "48 x 28" in out and out.count("P") >= 3
    side = tmp_path / "st.toml"
    assert (
        main(
            [
                "run",
                "--layout",
                str(maps_dir / "warehouse-10-20-10-2-1.map"),
                "-n",
                "5",
                "--write-stations",
                str(side),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "generated" in out and side.exists() and "dropoffs" in side.read_text()
    # the written side file loads back, with the same stations
    from vah.world import load_layout

    back = load_layout(side)
    gen = load_layout(maps_dir / "warehouse-10-20-10-2-1.map", robots=5)
    assert back.pickups == gen.pickups and back.dropoffs == gen.dropoffs and back.grid.width == 161


def test_methods_lists_all(capsys):
    assert main(["methods"]) == 0
    out = capsys.readouterr().out
    for m in ("nominal", "naive", "verify-min", "verify-all", "rule-vah", "vah"):
        assert re.search(rf"^{m}\s", out, re.M)


def test_readme_python_example_runs():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "README has a Python example"
    ns: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), ns)  # noqa: S102
    assert ns["result"].status == "ok"


def test_run_with_llm_verifier_over_http(capsys):
    """`vah run --verifier llm` against a local chat-completions server: an answer
    that never validates is repaired, then falls back, and is counted."""
    from vah.llm.fake_server import FakeChatServer, Reply

    with FakeChatServer(default=Reply.json({"assignments": []})) as url:
        code = main(
            [
                "run",
                "-m",
                "vah",
                "-c",
                "low",
                "-n",
                "3",
                "-s",
                "1",
                "--json",
                "--verifier",
                "llm",
                "--llm-base-url",
                url,
                "--llm-model",
                "test-model",
            ]
        )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    m = data["metrics"]
    assert data["status"] == "ok"
    assert m["llm_calls"] >= 1 and m["llm_fallbacks"] >= 1 and m["llm_invalid_answers"] >= 1
    assert m["llm_attempts"] >= 3 * m["llm_fallbacks"]


def test_the_cli_and_the_sweep_workers_collect_cycles_rarely():
    """`vah.tune_gc`: the CLI sets the GC thresholds as it loads, the sweep pool's workers
    (forkserver: nothing inherited) in their initializer."""
    import gc

    import vah
    import vah.cli  # noqa: F401
    from vah.experiments.executors import map_ordered

    assert gc.get_threshold() == vah.GC_THRESHOLDS
    got = map_ordered(eval, ["__import__('gc').get_threshold()"] * 2, workers=2)
    assert got == [vah.GC_THRESHOLDS] * 2
