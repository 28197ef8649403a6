"""A seeded fuzz suite (issue 13): hostile maps, side files, sweep configs, traces, CLI
arguments and LLM answers. Every case must end in a clean run or in ONE line
``vah: error: ...`` with exit 2: never a traceback, never a hang.

Profiles (README "Limits and errors"):

- CI (default): ``VAH_FUZZ_CASES`` unset, a few dozen cases per target, well under a minute
  of CPU on top of the suite;
- long, by hand: ``VAH_FUZZ_CASES=2000 pytest tests/test_fuzz.py -n 2`` (cases per
  target), and ``VAH_FUZZ_SEED`` to draw other cases. A failure names its case seed;
  ``VAH_FUZZ_SEED=<seed> VAH_FUZZ_CASES=1`` replays exactly that case.

Cases run in process through `vah.cli.main` (same boundary as the ``vah`` script); a
SIGALRM guard turns a hang into a failure. A few cases also run through the real entry
point in a subprocess with a timeout.
"""

from __future__ import annotations

import contextlib
import copy
import json
import os
import random
import signal
import subprocess
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import pytest

from vah.cli import main
from vah.errors import VahError

CASES = int(os.environ.get("VAH_FUZZ_CASES", "0") or 0)
SEED = int(os.environ.get("VAH_FUZZ_SEED", "0") or 0)
HANG_S = 120  # a hang guard, not a speed threshold: any case takes well under a second


def n_cases(default: int) -> int:
    return CASES or default


def seeds(default: int) -> list[int]:
    return [SEED + k for k in range(n_cases(default))]


class Hang(Exception):
    pass


@contextlib.contextmanager
def no_hang(what: str):
    def on_alarm(signum, frame):
        raise Hang(f"{what}: no answer within {HANG_S} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(HANG_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def cli_ok(capsys, args: list[str], what: str) -> int:
    """Run the CLI; assert a clean exit or one error line with exit 2."""
    with no_hang(what):
        code = main([str(a) for a in args])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err, (what, cap.err[-2000:])
    assert code in (0, 2), (what, code, cap.err[-500:])
    if code == 2:
        lines = cap.err.strip().splitlines()
        assert lines and lines[-1].startswith("vah: error: "), (what, cap.err[-500:])
        assert sum(ln.startswith("vah: error: ") for ln in lines) == 1, (what, cap.err[-500:])
        assert len(lines[-1]) < 600, what
    return code


# -- the mutator ---------------------------------------------------------------------------

HOSTILE_TEXT = [
    "",
    "\x00",
    "²",
    "٣",
    "9" * 5000,
    "-1",
    "1e400",
    "NaN",
    "Infinity",
    "\ufeff",
    "\u202e",
    "[" * 3000,
    "{" * 3000,
    "\r\n",
    "\t",
    "#",
    '"',
    "\\",
    "é",
    "\udcff",
    "0x10",
    "1_0",
    " " * 100,
]
HOSTILE_VALUES: list[Any] = [
    None,
    True,
    False,
    0,
    -1,
    1,
    2,
    3,
    2**31,
    2**63,
    10**30,
    -(10**30),
    0.5,
    -0.0,
    1e308,
    "",
    "x",
    "²",
    "\x00",
    "a" * 5000,
    [],
    [[]],
    [1, 2],
    [[1, 2]],
    [-1, 5],
    [[0, 0]] * 3,
    {},
    {"a": 1},
    [1.5, 2],
    ["1", "2"],
    [[10**18, 0]],
]


def mutate_text(rng: random.Random, text: str, rounds: int | None = None) -> str:
    """A few random edits: replace / insert / delete spans, duplicate or drop lines, inject hostile
    text."""
    for _ in range(rounds or rng.randint(1, 4)):
        op = rng.randrange(7)
        i = rng.randrange(len(text) + 1)
        j = min(len(text), i + rng.randint(0, 20))
        if op == 0:
            text = text[:i] + rng.choice(HOSTILE_TEXT) + text[j:]
        elif op == 1:
            text = text[:i] + text[j:]
        elif op == 2:
            lines = text.split("\n")
            k = rng.randrange(len(lines))
            lines.insert(k, lines[k] * rng.choice([1, 2, 50]))
            text = "\n".join(lines)
        elif op == 3:
            lines = text.split("\n")
            del lines[rng.randrange(len(lines))]
            text = "\n".join(lines)
        elif op == 4:  # a digit becomes another number
            digits = [m for m in range(len(text)) if text[m].isdigit()]
            if digits:
                m = rng.choice(digits)
                text = (
                    text[:m]
                    + rng.choice(["0", "-1", "99999", "9" * 30, "²", "1.5", "x"])
                    + text[m + 1 :]
                )
        elif op == 5:
            text = text[: rng.randrange(len(text) + 1)]  # truncated
        else:
            text = text[:i] + chr(rng.randrange(0x20, 0x2FFF)) + text[i:]
    return text


def write_mutant(path: Path, rng: random.Random, text: str) -> None:
    out = mutate_text(rng, text)
    data = out.encode("utf-8", "surrogateescape")
    if rng.random() < 0.1:  # not UTF-8 at all
        k = rng.randrange(len(data) + 1)
        data = data[:k] + bytes([rng.randrange(0x80, 0x100)]) + data[k:]
    path.write_bytes(data)


def mutate_value(rng: random.Random, value: Any, depth: int = 0) -> Any:
    """``value`` with one random leaf (or subtree) replaced, a key dropped, or a type swapped."""
    if isinstance(value, dict) and value and depth < 8 and rng.random() < 0.85:
        v = dict(value)
        k = rng.choice(sorted(v, key=str))
        r = rng.random()
        if r < 0.1:
            del v[k]
        elif r < 0.15:
            v[rng.choice(["²", "9" * 30, "-1", "", "extra"])] = rng.choice(HOSTILE_VALUES)
        else:
            v[k] = mutate_value(rng, v[k], depth + 1)
        return v
    if isinstance(value, list) and value and depth < 8 and rng.random() < 0.85:
        v = list(value)
        k = rng.randrange(len(v))
        r = rng.random()
        if r < 0.1:
            del v[k]
        elif r < 0.15:
            v.append(copy.deepcopy(v[k]))
        else:
            v[k] = mutate_value(rng, v[k], depth + 1)
        return v
    return copy.deepcopy(rng.choice(HOSTILE_VALUES))


# -- inputs --------------------------------------------------------------------------------


def _data(name: str) -> str:
    return (resources.files("vah.world") / "data" / name).read_text(encoding="utf-8")


MAP_TEXT = _data("warehouse-48x28.map")
SIDE_TEXT = _data("warehouse-48x28.toml")


@pytest.fixture(scope="module")
def trace_data() -> dict:
    from vah import api
    from vah.trace.io import dumps

    res = api.run_methods(api.RunConfig(robots=3, seed=2, category="mixed", method="vah"), ["vah"])[
        0
    ]
    return json.loads(dumps(res.trace))


@pytest.mark.parametrize("seed", seeds(40))
def test_fuzz_maps(capsys, tmp_path, seed):
    rng = random.Random(f"map-{seed}")
    m = tmp_path / "w.map"
    write_mutant(m, rng, MAP_TEXT)
    if rng.random() < 0.5:  # with its side file: the map's stations must still fit
        (tmp_path / "w.toml").write_text(SIDE_TEXT.replace("warehouse-48x28.map", "w.map"))
    cli_ok(capsys, ["layout", "show", m, "-n", "3"], f"map case {seed}")


@pytest.mark.parametrize("seed", seeds(40))
def test_fuzz_side_files(capsys, tmp_path, seed):
    rng = random.Random(f"side-{seed}")
    (tmp_path / "w.map").write_text(MAP_TEXT)
    side = tmp_path / "s.toml"
    write_mutant(side, rng, SIDE_TEXT.replace("warehouse-48x28.map", "w.map"))
    cli_ok(capsys, ["layout", "show", side], f"side-file case {seed}")


SWEEP_FIELDS: dict[str, list[Any]] = {
    "robots": [[3], [0], [100000], [-1], [], [3, 3], "3", [1.5], [True], [10**30]],
    "categories": [["low"], ["none"], ["LOW"], [], "low", [1], ["low", "bogus"]],
    "methods": [["nominal"], ["vha"], [], "nominal", [None]],
    "reps": [1, 0, -1, 10**9, 1.5, "1", True],
    "seed": [0, -1, 2**63, "x", 0.5],
    "layout": ["/nonexistent.map", "/dev/zero", "/tmp", "", "x.toml", 5],
    "rho": [0, 2, 11, -1, "2"],
    "max_steps": [0, 1, -5, 10**20],
    "workers": [0, 1, -1, 10**6],
    "dask_timeout": [0, -1, 1e308, "nan"],
    "llm_timeout": [0, -1, 1e9, 5],
    "llm_max_retries": [-1, 11, 2],
    "verifier": ["llm", "deterministic", "bogus", 3],
    "operator": ["compromised", "llm", ""],
    "bogus_field": [1],
}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        return '""'
    return repr(v)


@pytest.mark.parametrize("seed", seeds(40))
def test_fuzz_sweep_configs(capsys, tmp_path, seed):
    from vah.experiments import build_config, load_toml

    rng = random.Random(f"sweep-{seed}")
    fields = {k: rng.choice(v) for k, v in SWEEP_FIELDS.items() if rng.random() < 0.3}
    text = "[experiment]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in fields.items())
    if rng.random() < 0.3:
        text = mutate_text(rng, text)
    cfg_path = tmp_path / "c.toml"
    cfg_path.write_text(text, encoding="utf-8", errors="surrogateescape")
    # the preflight alone (no run): a clean config or one VahError
    try:
        with no_hang(f"sweep case {seed}"):
            build_config(load_toml(cfg_path)).check()
    except VahError:
        pass
    # and through the CLI, with the grid forced small so a valid config stays quick
    cli_ok(
        capsys,
        [
            "experiment",
            "--config",
            cfg_path,
            "--robots",
            "3",
            "--reps",
            "1",
            "--categories",
            "low",
            "--methods",
            "nominal",
            "--workers",
            "1",
            "--out",
            tmp_path / "out",
            "--no-progress",
            "--no-report",
        ],
        f"sweep case {seed}: {text[:200]!r}",
    )


@pytest.mark.parametrize("seed", seeds(40))
def test_fuzz_traces(capsys, tmp_path, trace_data, seed):
    from vah.trace.io import dumps, load_trace

    rng = random.Random(f"trace-{seed}")
    p = tmp_path / "t.json"
    if rng.random() < 0.7:
        tr = trace_data
        for _ in range(rng.randint(1, 3)):
            tr = mutate_value(rng, tr)
        p.write_text(dumps(tr) if isinstance(tr, dict) else json.dumps(tr))
    else:
        write_mutant(p, rng, dumps(trace_data))
    try:
        data = load_trace(p)
    except VahError:
        data = None
    if data is not None:  # it passed the loader: every reader must cope
        from vah.viz.render import check_drawable
        from vah.viz.replay import replay_html

        check_drawable(data)
        with no_hang(f"trace case {seed}"):
            replay_html([data])
    cmd = rng.choice(
        [
            [
                "render",
                p,
                "--at",
                rng.choice(["0", "end", "t_H", "-1", "99999"]),
                "-o",
                tmp_path / "a.png",
                "--cell-px",
                "2",
            ],
            ["replay", p, "-o", tmp_path / "r.html"],
            ["animate", p, "-o", tmp_path / "a.gif", "--cell-px", "2", "--every", "50"],
            [
                "export",
                p,
                "-f",
                rng.choice(["mapf-visualizer", "scen", "bogus"]),
                "-o",
                tmp_path / "x.txt",
            ],
        ]
    )
    cli_ok(capsys, cmd, f"trace case {seed}")


_ARG_POOL: dict[str, list[str]] = {
    "-n": ["0", "-1", "abc", "1.5", "", "3", "²", "9" * 50, "1e3", "1001"],
    "-s": ["-1", "x", "0", "3", "9" * 30, "1.0"],
    "-m": ["vah", "vha", "", "nominal", "naive", "\x00"],
    "-c": ["low", "none", "kill", "LOW", "bogus", ""],
    "--layout": ["/nonexistent.map", "/dev/zero", "/tmp", "x.toml", "", "/etc/hostname"],
    "--trace": ["/dev/null", "/tmp", "/etc/hostname/x", "{tmp}/t.json"],
    "--replay": ["/dev/null", "{tmp}/r.html", "/tmp"],
    "--verifier": ["deterministic", "llm", "bogus"],
    "--operator": ["compromised", "bogus"],
    "--llm-timeout": ["nan", "0", "-1", "1e9"],
    "--llm-max-retries": ["-1", "99", "x"],
    "--out": ["/etc/hostname", "{tmp}/o", "/dev/null"],
    "--cell-px": ["0", "-1", "100000", "2", "x"],
    "--fps": ["nan", "inf", "-1", "0", "4"],
    "--at": ["0", "end", "t_H", "-5", "²", "9" * 5000],
    "--every": ["0", "-1", "1", "x"],
    "--bogus": ["1"],
}
_COMMANDS: dict[str, list[str]] = {
    "run": [
        "-n",
        "-s",
        "-m",
        "-c",
        "--layout",
        "--trace",
        "--replay",
        "--verifier",
        "--operator",
        "--llm-timeout",
        "--llm-max-retries",
        "--bogus",
    ],
    "demo": ["-n", "-s", "-c", "--out", "--layout", "--bogus"],
    "layout show": ["-n", "--bogus"],
    "render": ["--at", "--cell-px", "--out", "--bogus"],
    "animate": ["--fps", "--every", "--cell-px", "--out"],
    "replay": ["--out"],
    "experiment": ["--layout", "--verifier", "--llm-timeout", "--out", "--bogus"],
    "report": [],
    "bogus": [],
    "": [],
}


@pytest.mark.parametrize("seed", seeds(60))
def test_fuzz_cli_arguments(capsys, tmp_path, trace_data, seed):
    from vah.trace.io import dumps

    rng = random.Random(f"argv-{seed}")
    tr = tmp_path / "in.json"
    tr.write_text(dumps(trace_data))
    cmd = rng.choice(sorted(_COMMANDS))
    args = cmd.split()
    if cmd in ("render", "animate", "replay"):
        args.append(
            str(tr) if rng.random() < 0.8 else rng.choice(["/dev/zero", "/tmp", "/nonexistent"])
        )
    elif cmd in ("report",):
        args.append(rng.choice([str(tmp_path), "/nonexistent", "/dev/null"]))
    opts = _COMMANDS[cmd]
    for opt in rng.sample(opts, k=min(len(opts), rng.randint(0, 4))):
        args += [opt, rng.choice(_ARG_POOL[opt]).replace("{tmp}", str(tmp_path))]
    if cmd in ("render", "animate", "replay") and "--out" not in args:
        args += [
            "--out",
            str(tmp_path / {"render": "a.png", "animate": "a.gif", "replay": "r.html"}[cmd]),
        ]
    if cmd in ("run", "demo"):
        args += ["-n", rng.choice(["3", "4", "0", "x"])]  # a small fleet keeps valid runs quick
    if cmd == "demo":
        args += ["--method", "nominal,naive"]
    if cmd == "experiment":
        args += [
            "--robots",
            "3",
            "--reps",
            "1",
            "--categories",
            "low",
            "--methods",
            "nominal",
            "--workers",
            "1",
            "--no-progress",
            "--no-report",
        ]
        if "--out" not in args:
            args += ["--out", str(tmp_path / "e")]
    if cmd == "animate":
        args += ["--max-frames", "5", "--every", "1000"]
    if "llm" in args:
        args += ["--llm-base-url", "http://127.0.0.1:9/v1", "--llm-max-retries", "0"]
    cli_ok(capsys, args, f"argv case {seed}: {args}")


def _hostile_answer(rng: random.Random, good: dict) -> Any:
    from vah.llm.fake_server import Reply

    r = rng.random()
    if r < 0.25:
        return Reply.json(mutate_value(rng, good))
    if r < 0.4:
        return Reply.ok(mutate_text(rng, json.dumps(good)))
    if r < 0.5:
        return Reply(
            raw=rng.choice(
                [
                    '{"choices": "nope"}',
                    "[]",
                    "null",
                    '{"choices": [{"message": 1}]}',
                    "{",
                    '{"choices": [{"message": {"content": 5}, "finish_reason": "stop"}]}',
                ]
            )
        )
    if r < 0.55:
        return Reply.ok("[" * rng.choice([100, 10_000]) + "x" * rng.choice([10, 300_000]))
    if r < 0.6:
        return Reply.length()
    if r < 0.65:
        return Reply.empty()
    if r < 0.7:
        return Reply.error(
            rng.choice([400, 404, 500, 503]), message="x" * rng.choice([10, 100_000])
        )
    return Reply.json(good)


@pytest.mark.parametrize("seed", seeds(3))
def test_fuzz_llm_answers(capsys, tmp_path, seed):
    from tests.test_llm_run import is_verifier, perfect_model

    from vah.llm.fake_server import FakeChatServer
    from vah.trace import load_trace, validate_trace

    rng = random.Random(f"llm-{seed}")

    def script(body: dict):
        good = perfect_model(body)
        if not is_verifier(body):
            return good
        return _hostile_answer(rng, json.loads(good.content))

    tr = tmp_path / "t.json"
    with FakeChatServer(script) as url:
        code = cli_ok(
            capsys,
            [
                "run",
                "-m",
                "vah",
                "-c",
                rng.choice(["low", "high", "mixed"]),
                "-n",
                "4",
                "-s",
                str(seed),
                "--verifier",
                "llm",
                "--llm-base-url",
                url,
                "--llm-model",
                "fake",
                "--llm-max-retries",
                "0",
                "--llm-timeout",
                "30",
                "--trace",
                tr,
            ],
            f"llm case {seed}",
        )
    assert code == 0  # a hostile model never stops the run: it falls back
    data = load_trace(tr)
    assert validate_trace(data) == []
    for c in data["verifier_calls"]:
        assert c["valid"] is True and isinstance(c["llm_attempts"], list)
        assert c["fallback"] == (not any(a.get("valid") for a in c["llm_attempts"]))


@pytest.mark.parametrize(
    "args",
    [
        ["layout", "show", "{fifo}"],
        ["run", "-n", "abc"],
        ["render", "/dev/zero", "--at", "0", "-o", "{tmp}/a.png"],
        ["run", "-n", "3", "--trace", "/dev/null"],
        ["experiment", "--layout", "/nonexistent.map", "--out", "{tmp}/e"],
    ],
)
def test_fuzz_entry_point_in_a_subprocess(tmp_path, args):
    fifo = tmp_path / "f.map"
    os.mkfifo(fifo)
    argv = [a.replace("{fifo}", str(fifo)).replace("{tmp}", str(tmp_path)) for a in args]
    p = subprocess.run(
        [sys.executable, "-m", "vah", *argv],
        capture_output=True,
        text=True,
        timeout=HANG_S,
        stdin=subprocess.DEVNULL,
    )
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and p.stderr.startswith("vah: error: ")
