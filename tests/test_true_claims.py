"""Partly true claims and the Oracle reference (issue 15, parts 1 and 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from vah.claims import feasible_jobs
from vah.claims.real import SEALS, draw_real
from vah.errors import ClaimError
from vah.experiments import ExperimentConfig
from vah.experiments.sweep import run_fields
from vah.runner import RunConfig, run, run_methods
from vah.runner.run import claim_state, inject, scenario_for
from vah.trace import validate_trace

ALL = ["nominal", "oracle", "naive", "verify-min", "verify-all", "rule-vah", "vah"]


def _on_real(trace: dict) -> list[tuple[int, int]]:
    """(t, robot) of every robot standing on a real cell at or after t_H (read from the trace
    only)."""
    real = {tuple(c) for c in trace["real"]}
    return [
        (s["t"], i)
        for s in trace["steps"][trace["t_H"] :]
        for i, p in enumerate(s["positions"])
        if tuple(p) in real
    ]


def test_p0_draws_nothing_from_its_stream():
    sc = scenario_for(RunConfig(robots=6, seed=3, category="low"))
    st_ = claim_state(sc, 5)
    rng = np.random.default_rng(7)
    before = rng.bit_generator.state
    assert draw_real(frozenset({1, 2, 3}), st_, 0.0, rng).cells == frozenset()
    assert rng.bit_generator.state == before


@pytest.mark.parametrize("cat", ["low", "high", "mixed", "kill"])
def test_claim_does_not_depend_on_p(cat):
    """The real cells come from a new stream: t_H, X and its clusters are those of p = 0."""
    base = RunConfig(robots=8, seed=2, category=cat)
    sc = scenario_for(base)
    a = inject(sc, base)
    b = inject(sc, base.model_copy(update={"true_fraction": 0.5}))
    assert (a.t_H, a.claim, [q.cells for q in a.clusters]) == (
        b.t_H,
        b.claim,
        [q.cells for q in b.clusters],
    )
    assert a.real == frozenset() and b.real <= b.claim
    st_ = claim_state(sc, b.t_H)
    assert not feasible_jobs(st_, set(b.real))  # never seals a remaining job
    assert not (b.real & set(st_.pos))  # never under a robot


def test_p0_trace_has_no_reference_and_no_real():
    _, rs = run_methods(RunConfig(robots=6, seed=1, category="mixed"), ["nominal", "vah"])
    for r in rs:
        assert r.trace["real"] == [] and r.trace["true_fraction"] == 0.0
        assert "reference" not in r.trace and "excess_nominal" not in r.metrics


def test_p1_makes_every_claimed_cell_real():
    cfg = RunConfig(robots=6, seed=4, category="low", true_fraction=1.0)
    inj = inject(scenario_for(cfg), cfg)
    assert inj.real == inj.claim


def test_sealing_draws_are_redrawn_and_counted():
    # Kill seals drop-offs: real cells that would seal them for good are redrawn
    cfg = RunConfig(robots=8, seed=0, category="kill", true_fraction=0.5)
    sc = scenario_for(cfg)
    inj = inject(sc, cfg)
    assert inj.redraws.get(SEALS, 0) >= 1
    assert not feasible_jobs(claim_state(sc, inj.t_H), set(inj.real))
    with pytest.raises(ClaimError, match="real cells"):
        inject(sc, cfg.model_copy(update={"true_fraction": 1.0}))


@pytest.mark.parametrize("cat", ["low", "high", "mixed", "kill"])
def test_oracle_equals_nominal_at_p0(cat):
    for seed in range(3):
        _, (nom, ora) = run_methods(
            RunConfig(robots=8, seed=seed, category=cat), ["nominal", "oracle"]
        )
        assert ora.status == nom.status == "ok"
        assert ora.metrics == nom.metrics
        assert [s["positions"] for s in ora.trace["steps"]] == [
            s["positions"] for s in nom.trace["steps"]
        ]


def test_oracle_is_the_reference_and_its_excess_is_zero():
    cfg = RunConfig(robots=8, seed=1, category="high", true_fraction=0.5)
    _, rs = run_methods(cfg, ["nominal", "oracle", "naive", "vah"])
    by = {r.config.method: r for r in rs}
    assert by["oracle"].trace["real"]
    assert by["oracle"].metrics["excess"] == 0
    for r in rs:
        assert r.trace["reference"] == "oracle"
        assert r.trace["oracle_moves"] == by["oracle"].metrics["moves"]
        assert r.metrics["excess_nominal"] is not None
    # run() alone (no Oracle in the list) measures against the same Oracle
    alone = run(cfg.model_copy(update={"method": "vah"}))
    assert alone.metrics["excess"] == by["vah"].metrics["excess"]
    assert run(cfg.model_copy(update={"method": "oracle"})).metrics["excess"] == 0


@settings(max_examples=20, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    cat=st.sampled_from(["low", "high", "mixed", "kill"]),
    p=st.sampled_from([0.25, 0.5, 1.0]),
    n=st.sampled_from([3, 6]),
)
def test_no_robot_ever_stands_on_a_real_obstacle(seed, cat, p, n):
    cfg = RunConfig(robots=n, seed=seed, category=cat, true_fraction=p, record_plans=False)
    try:
        _, rs = run_methods(cfg, ALL)
    except ClaimError:
        assume(False)  # no admissible claim or real set for this seed (Kill at p = 1)
        return
    for r in rs:
        assert validate_trace(r.trace) == [], (r.config.method, validate_trace(r.trace)[:3])
        assert _on_real(r.trace) == []
        if r.config.method == "naive" and cat == "kill":
            assert r.status == "infeasible"
            continue
        assert r.status == "ok", (r.config.method, r.error)
        if r.config.method == "oracle":
            assert r.metrics["excess"] == 0


def test_rho0_robots_learn_a_real_cell_by_contact():
    """Blind robots (rho = 0) are stopped by a real obstacle, learn it and go round."""
    for seed in range(4):
        cfg = RunConfig(
            robots=6, seed=seed, category="low", true_fraction=1.0, rho=0, method="nominal"
        )
        r = run(cfg)
        assert validate_trace(r.trace) == [] and _on_real(r.trace) == []
        assert r.status == "ok"


def test_validator_flags_a_robot_on_a_real_cell():
    r = run(RunConfig(robots=6, seed=4, category="low", method="vah", true_fraction=1.0))
    tr = json.loads(json.dumps(r.trace))
    k = tr["t_H"] + 1
    tr["real"] = tr["real"] + [tr["steps"][k]["positions"][0]]
    tr["claim"] = tr["claim"] + [tr["steps"][k]["positions"][0]]
    kinds = {v.kind for v in validate_trace(tr)}
    assert "real obstacle" in kinds
    tr["claim"] = tr["claim"][:-1]
    assert "real cell" in {v.kind for v in validate_trace(tr)}


def test_cli_true_fraction(tmp_path):
    from vah.cli import app

    cli = CliRunner()
    res = cli.invoke(
        app,
        ["run", "-n", "6", "-s", "4", "-c", "low", "-m", "vah", "--true-fraction", "1", "--json"],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["real"] == out["claim"] and out["config"]["true_fraction"] == 1.0
    assert out["metrics"]["excess"] is not None
    bad = cli.invoke(app, ["run", "-c", "low", "--true-fraction", "1.5"])
    assert bad.exit_code == 2 and "--true-fraction" in bad.output


def test_sweep_field():
    cfg = ExperimentConfig(robots=(3,), categories=("low",), reps=1, true_fraction=0.25)
    # one value: an axis of one point
    assert cfg.true_fraction == (0.25,) and cfg.settings() == [(0.25, 1, 0)]
    assert "true_fraction" not in dict(run_fields(cfg))  # the axes come with each Job's setting
    assert cfg.identity()["true_fraction"] == [0.25]
    # stores written before the field resume
    assert "true_fraction" not in ExperimentConfig().identity()


def test_sweep_at_p_measures_against_oracle(tmp_path):
    from vah.experiments import run_sweep
    from vah.report import write_report

    cfg = ExperimentConfig(
        robots=(3,),
        categories=("low",),
        reps=2,
        methods=("naive", "oracle", "vah"),
        true_fraction=0.5,
        workers=1,
        progress=False,
    )
    s = run_sweep(cfg, tmp_path)
    assert s.failed == 0
    write_report(tmp_path, figures_too=False)
    rows = (tmp_path / "ccr.csv").read_text().splitlines()
    ora = [r for r in rows if ",oracle," in r]
    # the axis columns
    assert rows[0].startswith("true_fraction,claims,claim_every,category,N,method,ccr")
    assert ora and all(r.split(",")[6] in ("", "1.000000") for r in ora)  # Oracle's own D_m is 0
    assert "measured against Oracle" in (tmp_path / "report.md").read_text()
