"""Plug-ins (issue 14): --plugin on the CLI, the vah.plugins entry points, a 2-worker sweep."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from vah import api
from vah.cli import main
from vah.experiments import ResultsStore
from vah.registry import load_plugins
from vah.trace import validate_trace

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "vah_plugin_example.py"
VAH = Path(sys.executable).with_name("vah")


def test_version(capsys):
    import vah

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"vah {vah.__version__}"


def test_methods_and_verifiers_list_the_plugin(capsys):
    assert main(["methods", "--plugin", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "naive-reversed" in out and "vah " in out and "[plug-in " in out
    assert main(["verifiers", "--plugin", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "counting" in out and "deterministic" in out and "llm" in out
    # loading the same file again (another command, the same process) is a no-op, not a duplicate
    assert main(["verifiers", "--plugin", str(EXAMPLE)]) == 0


def test_run_a_plugin_method_and_verifier(tmp_path, capsys):
    tr = tmp_path / "t.json"
    assert (
        main(
            [
                "run",
                "--plugin",
                str(EXAMPLE),
                "-m",
                "naive-reversed",
                "-c",
                "mixed",
                "-n",
                "6",
                "-s",
                "1",
                "--trace",
                str(tr),
            ]
        )
        == 0
    )
    t = api.load_trace(tr)
    assert t["method"] == "naive-reversed" and t["status"] == "ok" and validate_trace(t) == []
    capsys.readouterr()
    assert (
        main(
            [
                "run",
                "--plugin",
                str(EXAMPLE),
                "-m",
                "vah",
                "--verifier",
                "counting",
                "-c",
                "low",
                "-n",
                "6",
                "--json",
            ]
        )
        == 0
    )
    import json

    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "ok" and data["config"]["verifier"] == "counting"


def test_bad_plugins_fail_in_one_line(tmp_path, capsys):
    assert main(["methods", "--plugin", str(tmp_path / "missing.py")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("vah: error: --plugin") and "no such file" in err and "\n" not in err
    bad = tmp_path / "bad_plugin.py"
    bad.write_text("raise RuntimeError('boom')\n")
    assert main(["methods", "--plugin", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "RuntimeError: boom" in err and "\n" not in err
    assert main(["methods", "--plugin", "no_such_module_xyz"]) == 2
    assert "no module named 'no_such_module_xyz'" in capsys.readouterr().err


def test_entry_point_plugins_load(tmp_path, monkeypatch):
    (tmp_path / "ep_plugin_mod.py").write_text(
        "from vah import api\n"
        "from vah.methods.naive import NaiveReplan\n"
        "api.METHODS.register('ep-naive', 'entry-point test method', NaiveReplan)\n"
    )
    dist = tmp_path / "ep_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: ep-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[vah.plugins]\nep = ep_plugin_mod\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    keys = load_plugins()
    assert "ep_plugin_mod" in keys
    assert api.METHODS.spec("ep-naive").origin == "ep_plugin_mod"


def test_two_worker_sweep_loads_the_plugin(tmp_path):
    # a fresh process (the installed CLI) so that the workers start from nothing but the Job
    out = tmp_path / "res"
    cmd = [
        str(VAH),
        "experiment",
        "--plugin",
        str(EXAMPLE),
        "-m",
        "naive,naive-reversed,vah",
        "--verifier",
        "counting",
        "-n",
        "3",
        "-c",
        "low",
        "--reps",
        "2",
        "--workers",
        "2",
        "--no-progress",
        "-o",
        str(out),
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr
    with ResultsStore(out) as st:
        runs = st.runs()
    assert {r["method"] for r in runs} == {"naive", "naive-reversed", "vah"}
    assert len(runs) == 6 and all(r["status"] == "ok" for r in runs)
    assert 'plugins = ["' + str(EXAMPLE) + '"]' in (out / "config.toml").read_text()
    rep = (out / "report.md").read_text()
    assert "vah_plugin_example.py" in rep and "`naive-reversed`" in rep
    assert (
        "sweep: N = 3 x low x 2 reps" in p.stderr
        and "[" not in p.stderr.split("sweep:")[1].split(";")[0]
    )
