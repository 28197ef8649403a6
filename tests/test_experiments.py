"""Sweeps (issue 7): CLI end to end, resume after a real SIGKILL, local pool vs dask, seeds,
config."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vah.cli import main
from vah.experiments import (
    ExperimentConfig,
    ResultsStore,
    build_config,
    dump_toml,
    load_toml,
    repetition_seed,
    stable,
)
from vah.report import write_report
from vah.runner import RunConfig, run_methods

VAH = Path(sys.executable).with_name("vah")
SMALL = [
    "--robots",
    "3",
    "--categories",
    "low,kill",
    "--methods",
    "nominal,naive",
    "--reps",
    "2",
    "--no-progress",
]


def _rows(d: Path) -> list[dict]:
    with ResultsStore(d) as st:
        return stable(st.runs()), stable(st.repetitions())


def _tables(d: Path) -> dict[str, str]:
    write_report(d, figures_too=False)
    return {n: (d / n).read_text() for n in ("ccr.csv", "coverage.csv", "summary.csv")}


def test_seeds_are_a_pure_function_of_the_key() -> None:
    a = repetition_seed(0, 12, "mixed", 3)
    assert a == repetition_seed(0, 12, "mixed", 3)
    keys = {
        (n, c, r, k) for n in (3, 12) for c in ("low", "kill") for r in range(3) for k in range(2)
    }
    seeds = {repetition_seed(7, *key) for key in keys}
    assert len(seeds) == len(keys)  # no two repetitions or attempts share a seed
    assert repetition_seed(1, 12, "mixed", 3) != a
    assert all(0 <= s < 2**63 for s in seeds)


def test_config_toml_round_trip(tmp_path: Path) -> None:
    cfg = ExperimentConfig(
        robots=(3, 6), categories=("low",), methods=("nominal", "naive"), reps=4, seed=9, workers=1
    )
    p = tmp_path / "c.toml"
    p.write_text(dump_toml(cfg))
    assert build_config(load_toml(p)) == cfg
    p.write_text("[experiment]\nrobots = [3]\nbogus = 1\n")
    assert main(["experiment", "--config", str(p), "--out", str(tmp_path / "x")]) == 2


def test_small_sweep_end_to_end_through_the_cli(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "res"
    assert main(["experiment", *SMALL, "--seed", "3", "--workers", "1", "--out", str(out)]) == 0
    for name in (
        "results.sqlite",
        "config.toml",
        "ccr.csv",
        "coverage.csv",
        "summary.csv",
        "report.md",
        "figures/soc_makespan.png",
        "figures/soc_makespan.pdf",
        "figures/mixed_soc_tm_tv.png",
        "figures/mixed_soc_tm_tv.pdf",
        "figures/snapshot.png",
        "figures/snapshot.pdf",
    ):
        assert (out / name).is_file(), name
    with ResultsStore(out) as st:
        runs, reps = st.runs(), st.repetitions()
    assert len(reps) == 4 and len(runs) == 8
    assert {(r["category"], r["method"], r["status"]) for r in runs if r["status"] != "ok"} == {
        ("kill", "naive", "infeasible")
    }
    md = (out / "report.md").read_text()
    assert "## Cascade containment ratio" in md and "## Redraws" in md and "## Failed runs" in md
    assert "## LLM counters" in md
    # the stored config re-runs the same sweep
    assert (
        build_config(load_toml(out / "config.toml")).identity()
        == ExperimentConfig(
            robots=(3,), categories=("low", "kill"), methods=("nominal", "naive"), reps=2, seed=3
        ).identity()
    )
    # any run re-runs alone, from its stored seed, with the same metrics
    r = next(r for r in runs if r["method"] == "naive" and r["category"] == "low")
    _, (res,) = run_methods(
        RunConfig(robots=3, seed=r["seed"], category="low", method="naive"), ["naive"]
    )
    assert (res.metrics["soc"], res.metrics["excess"], res.trace["t_H"]) == (
        r["soc"],
        r["excess"],
        r["t_H"],
    )
    # a second sweep into the same directory needs --resume; with it, nothing is re-run
    assert main(["experiment", *SMALL, "--seed", "3", "--out", str(out)]) == 2
    assert (
        main(["experiment", *SMALL, "--seed", "3", "--out", str(out), "--resume", "--no-report"])
        == 0
    )
    assert "4 already stored" in capsys.readouterr().err
    # other identity
    assert main(["experiment", *SMALL, "--seed", "4", "--out", str(out), "--resume"]) == 2
    assert main(["report", str(out), "--no-figures"]) == 0
    assert main(["report", str(tmp_path / "nothing")]) == 2


def test_resume_after_sigkill_gives_identical_tables(tmp_path: Path) -> None:
    args = [
        "--robots",
        "6,12",
        "--categories",
        "low,high,mixed,kill",
        "--methods",
        "nominal,naive",
        "--reps",
        "15",
        "--seed",
        "11",
        "--no-progress",
        "--no-report",
    ]
    total = 2 * 4 * 15
    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        [str(VAH), "experiment", *args, "--workers", "2", "--out", str(killed)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    db = killed / "results.sqlite"
    stored = 0
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if db.exists():
                try:
                    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1)
                    stored = con.execute("SELECT COUNT(*) FROM repetitions").fetchone()[0]
                    con.close()
                except sqlite3.Error:
                    stored = 0  # schema not there yet
            if stored >= 10:
                break
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool workers, mid-run
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the sweep finished before it could be killed"
    with ResultsStore(killed) as st:
        assert st.con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        n_reps = st.count("repetitions")
        assert 0 < n_reps < total
        # every stored repetition is whole: a repetition and its runs commit together
        assert st.count("runs") == 2 * n_reps
    assert main(["experiment", *args, "--workers", "2", "--out", str(killed), "--resume"]) == 0
    ref = tmp_path / "ref"
    assert main(["experiment", *args, "--workers", "1", "--out", str(ref)]) == 0
    with ResultsStore(killed) as st:
        assert st.count("repetitions") == total and st.count("runs") == 2 * total
        dup = st.con.execute(
            "SELECT COUNT(*) FROM (SELECT DISTINCT robots, category, rep, method FROM runs)"
        )
        assert dup.fetchone()[0] == 2 * total
    assert _rows(killed) == _rows(ref)
    assert _tables(killed) == _tables(ref)


def test_local_pool_threads_and_dask_give_identical_rows(tmp_path: Path) -> None:
    from dask.distributed import LocalCluster

    args = [
        "--robots",
        "3,6",
        "--categories",
        "low,high,mixed,kill",
        "--methods",
        "nominal,naive",
        "--reps",
        "2",
        "--seed",
        "5",
        "--no-progress",
        "--no-report",
    ]
    assert main(["experiment", *args, "--workers", "2", "--out", str(tmp_path / "pool")]) == 0
    assert (
        main(["experiment", *args, "--llm-concurrency", "3", "--out", str(tmp_path / "threads")])
        == 0
    )
    with LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        assert (
            main(
                [
                    "experiment",
                    *args,
                    "--dask-scheduler",
                    cluster.scheduler_address,
                    "--out",
                    str(tmp_path / "dask"),
                ]
            )
            == 0
        )
    pool = _rows(tmp_path / "pool")
    assert len(pool[0]) == 2 * 4 * 2 * 2
    assert _rows(tmp_path / "threads") == pool
    assert _rows(tmp_path / "dask") == pool


def test_unreachable_dask_scheduler_is_an_experiment_error(tmp_path: Path) -> None:
    args = [
        "--robots",
        "3",
        "--categories",
        "low",
        "--methods",
        "nominal",
        "--reps",
        "1",
        "--no-progress",
    ]
    assert (
        main(
            [
                "experiment",
                *args,
                "--dask-scheduler",
                "tcp://127.0.0.1:9",
                "--dask-timeout",
                "1",
                "--out",
                str(tmp_path / "d"),
            ]
        )
        == 2
    )


def test_failed_injections_are_redrawn_with_new_seeds_and_counted(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import vah.runner
    from vah.errors import ClaimError, OperatorError
    from vah.experiments import Job, run_repetition

    real = vah.runner.run_methods
    seen: list[int] = []

    def refuse_first(cfg, methods):
        seen.append(cfg.seed)
        if len(seen) == 1:
            raise OperatorError("operator 'llm' refused the claim")
        return real(cfg, methods)

    monkeypatch.setattr(vah.runner, "run_methods", refuse_first)
    r = run_repetition(Job(3, "low", 0, 0, ("nominal", "naive")))
    assert r.status == "ok" and r.attempt == 1
    assert seen == [repetition_seed(0, 3, "low", 0, 0), repetition_seed(0, 3, "low", 0, 1)]
    assert r.seed == seen[1]
    assert r.redraws.get("OperatorError: operator 'llm' refused the claim") == 1
    assert [x["method"] for x in r.runs] == ["nominal", "naive"]

    def never(cfg, methods):
        raise ClaimError("no admissible claim")

    monkeypatch.setattr(vah.runner, "run_methods", never)
    r = run_repetition(Job(3, "low", 0, 0, ("nominal",), max_attempts=3))
    assert r.status == "failed" and r.runs == [] and r.draws == 3
    assert r.redraws == {"ClaimError: no admissible claim": 3}


def test_a_broken_method_is_isolated_and_recorded(monkeypatch: pytest.MonkeyPatch) -> None:
    import vah.runner
    from vah.experiments import Job, run_repetition

    real = vah.runner.run_methods

    def naive_breaks(cfg, methods):
        if "naive" in methods:
            raise RuntimeError("bug in naive")
        return real(cfg, methods)

    monkeypatch.setattr(vah.runner, "run_methods", naive_breaks)
    r = run_repetition(Job(3, "low", 0, 0, ("nominal", "naive")))
    assert r.status == "ok" and r.t_H is not None
    st = {x["method"]: (x["status"], x["error"]) for x in r.runs}
    assert st["nominal"][0] == "ok" and st["naive"] == ("error", "RuntimeError: bug in naive")


def test_resume_adds_methods_to_stored_repetitions(tmp_path: Path) -> None:
    base = [
        "--robots",
        "3",
        "--categories",
        "low,mixed",
        "--reps",
        "2",
        "--seed",
        "8",
        "--no-progress",
        "--no-report",
        "--workers",
        "1",
    ]
    grow = tmp_path / "grow"
    assert main(["experiment", *base, "--methods", "nominal", "--out", str(grow)]) == 0
    assert (
        main(["experiment", *base, "--methods", "nominal,naive", "--out", str(grow), "--resume"])
        == 0
    )
    fresh = tmp_path / "fresh"
    assert main(["experiment", *base, "--methods", "nominal,naive", "--out", str(fresh)]) == 0
    assert _rows(grow) == _rows(fresh)
    assert 'methods = ["nominal", "naive"]' in (grow / "config.toml").read_text()


def test_preset_then_config_then_flags(tmp_path: Path) -> None:
    from vah.experiments import PAPER_METHODS, presets

    cfg = build_config(presets()["paper"])
    assert (cfg.robots, cfg.categories, cfg.reps) == (
        (3, 6, 9, 12),
        ("low", "high", "mixed", "kill"),
        15,
    )
    assert set(cfg.resolved_methods()) <= set(PAPER_METHODS) and "naive" in cfg.resolved_methods()
    toml = tmp_path / "c.toml"
    toml.write_text("[experiment]\nreps = 1\ncategories = ['low']\nmethods = ['nominal']\n")
    out = tmp_path / "p"
    assert (
        main(
            [
                "experiment",
                "--preset",
                "paper",
                "--config",
                str(toml),
                "--robots",
                "3",
                "--workers",
                "1",
                "--no-progress",
                "--no-report",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    got = build_config(load_toml(out / "config.toml"))
    assert (got.robots, got.categories, got.methods, got.reps) == ((3,), ("low",), ("nominal",), 1)
    assert main(["experiment", "--preset", "nope", "--out", str(out)]) == 2


def test_llm_sweep_through_a_local_endpoint(tmp_path):
    """`vah experiment --verifier llm` against a local chat-completions server: an
    answer that never validates falls back, and the counters reach the store."""
    import sqlite3

    from vah.cli import main as cli_main
    from vah.llm.fake_server import FakeChatServer, Reply

    out = tmp_path / "llm"
    with FakeChatServer(default=Reply.json({"assignments": []})) as url:
        code = cli_main(
            [
                "experiment",
                "--robots",
                "3",
                "--categories",
                "low",
                "--methods",
                "naive,vah",
                "--reps",
                "2",
                "--out",
                str(out),
                "--llm-concurrency",
                "2",
                "--verifier",
                "llm",
                "--llm-base-url",
                url,
                "--llm-model",
                "m",
                "--no-progress",
                "--no-report",
            ]
        )
    assert code == 0
    rows = (
        sqlite3.connect(out / "results.sqlite")
        .execute("select llm_calls, llm_fallbacks from runs where method = 'vah'")
        .fetchall()
    )
    assert len(rows) == 2 and all(c >= 1 and f >= 1 for c, f in rows)
    assert "llm_base_url" in (out / "config.toml").read_text()
