"""The sweep axes p (--true-fraction), K (--claims) and T (--claim-every) of `vah experiment`:
every repetition once per setting, paired seeds, resumable, CSVs and report with the axis columns,
stores of schema 1 migrated."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest
from typer.testing import CliRunner

from vah.experiments import ExperimentConfig, ResultsStore, run_sweep, stable
from vah.experiments.store import DB_NAME, SCHEMA_VERSION
from vah.experiments.worker import LLM_COLUMNS, METRIC_COLUMNS
from vah.report import write_report


def _cfg(**kw) -> ExperimentConfig:
    base = {
        "robots": (3,),
        "categories": ("low",),
        "methods": ("naive", "oracle", "vah"),
        "reps": 2,
        "workers": 1,
        "progress": False,
    }
    return ExperimentConfig(**{**base, **kw})


def test_settings_are_the_product_of_the_axes_with_one_claim_collapsed():
    cfg = _cfg(true_fraction=(0, 0.5), claims=(1, 3), claim_every=(5, 8))
    assert cfg.settings() == [
        (0.0, 1, 0),
        (0.0, 3, 5),
        (0.0, 3, 8),
        (0.5, 1, 0),
        (0.5, 3, 5),
        (0.5, 3, 8),
    ]
    assert _cfg().settings() == [(0.0, 1, 0)]
    assert "true_fraction" not in _cfg().identity() and "claims" not in _cfg().identity()
    assert _cfg(true_fraction=(0.0, 0.25)).identity()["true_fraction"] == [0.0, 0.25]
    with pytest.raises(ValueError):
        _cfg(true_fraction=(0.5, 1.5))


def test_axes_sweep_pairs_seeds_and_matches_single_setting_sweeps(tmp_path: Path):
    run_sweep(_cfg(true_fraction=(0.0, 0.5), claims=(1, 2), claim_every=(6,)), tmp_path / "ax")
    run_sweep(_cfg(), tmp_path / "p0")
    run_sweep(_cfg(true_fraction=(0.5,), claims=(2,), claim_every=(6,)), tmp_path / "p5k2")
    with ResultsStore(tmp_path / "ax") as st:
        runs, reps = st.runs(), st.repetitions()
    assert len(reps) == 2 * 4 and len(runs) == 2 * 4 * 3
    # the seed, t_H and first claim of a repetition are the same at every setting
    for rep in (0, 1):
        mine = [r for r in reps if r["rep"] == rep]
        assert len({(r["seed"], r["t_H"]) for r in mine}) == 1
    # each setting's rows are those of a sweep run at that setting alone
    for d, s in (("p0", (0.0, 1, 0)), ("p5k2", (0.5, 2, 6))):
        with ResultsStore(tmp_path / d) as st:
            alone = stable(st.runs())
        assert (
            stable([r for r in runs if (r["true_fraction"], r["claims"], r["claim_every"]) == s])
            == alone
        )
    files = write_report(tmp_path / "ax", figures_too=True)
    ccr = files["ccr.csv"].read_text().splitlines()
    assert ccr[0].startswith("true_fraction,claims,claim_every,category,N,method,ccr")
    # Oracle's D_m is 0 at p > 0
    assert any(r.startswith("0.500000,2,6,low,3,oracle,1.000000") for r in ccr)
    assert (
        files["runs.csv"]
        .read_text()
        .splitlines()[0]
        .startswith("true_fraction,claims,claim_every,")
    )
    text = files["report.md"].read_text()
    assert (
        "### p = 0.5, K = 2, T = 6" in text
        and "Sweep axes: every repetition at 4 setting(s)" in text
    )
    for name in ("true_fraction", "claims"):
        assert (tmp_path / "ax" / "figures" / f"{name}.png").exists()
        assert (tmp_path / "ax" / "figures" / f"{name}-wide.pdf").exists()
    # the paper's setting alone: no axis column (the CSVs of sweeps before the axes)
    plain = write_report(tmp_path / "p0", figures_too=False)
    assert plain["ccr.csv"].read_text().startswith("category,N,method,ccr")


def test_resume_grows_an_axis_and_runs_only_the_new_settings(tmp_path: Path):
    out = tmp_path / "s"
    s1 = run_sweep(_cfg(true_fraction=(0.0,)), out)
    assert s1.planned == 2
    with pytest.raises(Exception, match="already holds results"):
        run_sweep(_cfg(true_fraction=(0.0, 0.5)), out)
    s2 = run_sweep(_cfg(true_fraction=(0.0, 0.5)), out, resume=True)
    assert (s2.planned, s2.skipped) == (2, 2)
    s3 = run_sweep(_cfg(true_fraction=(0.5,), claims=(1, 3)), out, resume=True)
    assert (s3.planned, s3.skipped) == (2, 2)
    with ResultsStore(out) as st:
        ident = st.meta_json("identity")
        keys = {(r["true_fraction"], r["claims"], r["claim_every"]) for r in st.repetitions()}
    assert (
        ident["true_fraction"] == [0.0, 0.5]
        and ident["claims"] == [1, 3]
        and ident["claim_every"] == [10]
    )
    assert keys == {(0.0, 1, 0), (0.5, 1, 0), (0.5, 3, 10)}
    assert "true_fraction = [0.0, 0.5]" in (out / "config.toml").read_text()


def test_near_real_is_counted_where_claimed_cells_are_real(tmp_path: Path):
    run_sweep(_cfg(true_fraction=(1.0,), reps=2), tmp_path)
    with ResultsStore(tmp_path) as st:
        rows = st.runs()
    assert all("near_real" in r["metrics"] for r in rows)
    # every claimed cell real: robots pass by them
    assert any(r["metrics"]["near_real"] > 0 for r in rows)
    run_sweep(_cfg(reps=1), tmp_path / "p0")
    with ResultsStore(tmp_path / "p0") as st:
        assert all("near_real" not in r["metrics"] for r in st.runs())  # p = 0: the rows of before


def test_cli_axes_and_bad_values(tmp_path: Path, capsys: pytest.CaptureFixture):
    from vah.cli import app, main

    out = tmp_path / "c"
    r = CliRunner().invoke(
        app,
        [
            "experiment",
            "-n",
            "3",
            "-c",
            "low",
            "-m",
            "naive,vah",
            "--reps",
            "1",
            "--workers",
            "1",
            "--no-progress",
            "--true-fraction",
            "0,1",
            "--claims",
            "1,2",
            "--claim-every",
            "5",
            "--out",
            str(out),
        ],
    )
    assert r.exit_code == 0, r.output
    assert "4 setting(s)" in r.output
    for bad in (
        ["--true-fraction", "0,x"],
        ["--true-fraction", "0,2"],
        ["--claims", "0"],
        ["--claim-every", "a"],
    ):
        code = main(
            [
                "experiment",
                "-n",
                "3",
                "-c",
                "low",
                "--reps",
                "1",
                *bad,
                "--out",
                str(tmp_path / "bad"),
            ]
        )
        err = capsys.readouterr().err
        name = bad[0].lstrip("-")
        assert (
            code == 2 and err.count("\n") == 1 and (name in err or name.replace("-", "_") in err)
        ), (bad, err)


V1_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE sweeps (id INTEGER PRIMARY KEY AUTOINCREMENT, started REAL NOT NULL, \
config TEXT NOT NULL,
    code_version TEXT NOT NULL);
CREATE TABLE repetitions (
    robots INTEGER NOT NULL, category TEXT NOT NULL, rep INTEGER NOT NULL,
    status TEXT NOT NULL, seed INTEGER, attempt INTEGER NOT NULL, t_H INTEGER, claim_size INTEGER,
    draws INTEGER NOT NULL, redraws TEXT NOT NULL, operator_stats TEXT NOT NULL, error TEXT, \
wall REAL NOT NULL,
    code_version TEXT NOT NULL, finished REAL NOT NULL, PRIMARY KEY (robots, category, rep));
CREATE TABLE runs (
    robots INTEGER NOT NULL, category TEXT NOT NULL, rep INTEGER NOT NULL, method TEXT NOT NULL,
    seed INTEGER, t_H INTEGER, claim_size INTEGER, status TEXT NOT NULL, error TEXT, METRICS,
    metrics TEXT NOT NULL, wall REAL NOT NULL, code_version TEXT NOT NULL,
    PRIMARY KEY (robots, category, rep, method),
    FOREIGN KEY (robots, category, rep) REFERENCES repetitions (robots, category, rep));
"""


def _as_v1(src: Path, dst: Path, identity: dict) -> None:
    """A schema-1 store holding the rows of ``src`` (a sweep at one setting), as vah wrote before
    the axes."""
    dst.mkdir()
    con = sqlite3.connect(dst / DB_NAME)
    con.executescript(
        V1_SCHEMA.replace("METRICS", ", ".join(f'"{c}"' for c in (*METRIC_COLUMNS, *LLM_COLUMNS)))
    )
    old = sqlite3.connect(src / DB_NAME)
    for table in ("repetitions", "runs"):
        cols = [r[1] for r in con.execute(f"PRAGMA table_info({table})")]
        names = ", ".join(f'"{c}"' for c in cols)
        for row in old.execute(f"SELECT {names} FROM {table}"):
            con.execute(f"INSERT INTO {table} ({names}) VALUES ({', '.join('?' * len(cols))})", row)
    con.execute("INSERT INTO meta VALUES ('schema_version', '1')")
    con.execute("INSERT INTO meta VALUES ('identity', ?)", (json.dumps(identity),))
    con.commit()
    con.close()
    old.close()


def test_a_schema_1_store_is_migrated_and_resumed(tmp_path: Path):
    cfg = _cfg(true_fraction=(0.25,))
    run_sweep(cfg, tmp_path / "v2")
    ident = {**cfg.identity(), "true_fraction": 0.25}  # schema 1 stored p as one number
    _as_v1(tmp_path / "v2", tmp_path / "v1", ident)
    with ResultsStore(tmp_path / "v1") as st:
        assert st.meta("schema_version") == str(SCHEMA_VERSION)
        migrated = st.runs()
    with ResultsStore(tmp_path / "v2") as st:
        assert stable(migrated) == stable(st.runs())  # every row, now with its setting (0.25, 1, 0)
    s = run_sweep(_cfg(true_fraction=(0.25, 0.5)), tmp_path / "v1", resume=True)
    assert (s.planned, s.skipped) == (2, 2)
