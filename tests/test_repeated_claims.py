"""Repeated claims (issue 15, part 3): K claims, T steps apart, every method reacting."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from vah.experiments import ExperimentConfig
from vah.experiments.sweep import run_fields
from vah.runner import RunConfig, run, run_methods
from vah.trace import validate_trace

ALL = ["nominal", "oracle", "naive", "verify-min", "verify-all", "rule-vah", "vah"]


def _cells(inj: dict) -> set[tuple[int, int]]:
    return {tuple(c) for c in inj["cells"]}


def test_one_claim_is_the_paper_setting():
    """K = 1: one injection, the claim at t_H, and no counter or field of repeated claims."""
    r = run(RunConfig(robots=6, seed=1, method="vah", category="mixed"))
    (inj,) = r.trace["injections"]
    assert inj["t"] == r.trace["t_H"] and _cells(inj) == {tuple(c) for c in r.trace["claim"]}
    assert inj["real"] == r.trace["real"] == []
    assert "claims_injected" not in r.counters and "skipped_injections" not in r.trace
    assert sum(e["type"] == "claim" for s in r.trace["steps"] for e in s["events"]) == 1


def test_no_claim_has_no_injection():
    r = run(RunConfig(robots=3, seed=0))
    assert r.trace["injections"] == []


@pytest.mark.parametrize("method", ALL)
def test_injections_listed_in_the_trace(method):
    cfg = RunConfig(
        robots=6, seed=1, method=method, category="low", claims=3, claim_every=5, true_fraction=0.3
    )
    r = run(cfg)
    tr = r.trace
    inj = tr["injections"]
    assert tr["claims"] == 3 and tr["claim_every"] == 5
    assert inj[0]["t"] == tr["t_H"] and _cells(inj[0]) == {tuple(c) for c in tr["claim"]}
    assert {tuple(c) for c in inj[0]["real"]} == {tuple(c) for c in tr["real"]}
    made = [i["t"] for i in inj]
    skipped = [s["t"] for s in tr.get("skipped_injections", [])]
    assert sorted(made + skipped) == [tr["t_H"] + 5 * k for k in range(len(made) + len(skipped))]
    assert len(made) >= 2  # this seed's later claims can be drawn
    seen: set = set()
    for i in inj:
        assert not _cells(i) & seen  # a later claim only claims new cells
        assert {tuple(c) for c in i["real"]} <= _cells(i)
        seen |= _cells(i)
        step = tr["steps"][i["t"]]
        assert any(e["type"] == "claim" for e in step["events"])  # logged at its own step
        assert not _cells(i) & {tuple(p) for p in step["positions"]}  # never under a robot
    assert r.counters["claims_injected"] == len(made)
    assert validate_trace(tr) == []


@pytest.mark.parametrize("method", ALL)
def test_validator_passes_over_many_seeds_with_three_claims(method):
    """The trace validator is the oracle: K = 3 under every method and category, p in {0, 0.5}."""
    for seed in range(24):
        cat = ("low", "high", "mixed")[seed % 3]
        p = 0.5 if seed % 2 else 0.0
        r = run(
            RunConfig(
                robots=3 + seed % 4,
                seed=seed,
                method=method,
                category=cat,
                claims=3,
                claim_every=4,
                true_fraction=p,
                max_steps=600,
            )
        )
        assert r.status == "ok", (seed, r.error)
        assert validate_trace(r.trace) == [], (seed, cat, p)


def test_same_command_same_numbers():
    cfg = RunConfig(
        robots=6,
        seed=4,
        method="vah",
        category="mixed",
        claims=3,
        claim_every=6,
        true_fraction=0.25,
    )
    a = json.dumps(run(cfg).trace, sort_keys=True)
    b = json.dumps(run(cfg).trace, sort_keys=True)
    assert a == b


def test_later_claims_do_not_move_the_first():
    """The first claim's streams are untouched by K: t_H, X and the real cells of K = 1."""
    one = RunConfig(robots=6, seed=2, method="naive", category="high", true_fraction=0.5)
    a = run(one).trace
    b = run(one.model_copy(update={"claims": 3})).trace
    assert (a["t_H"], a["claim"], a["real"], a["clusters"]) == (
        b["t_H"],
        b["claim"],
        b["real"],
        b["clusters"],
    )
    # identical until the second claim
    assert b["steps"][: b["t_H"] + 10] == a["steps"][: a["t_H"] + 10]


def test_metrics_cover_every_claim():
    r = run(RunConfig(robots=6, seed=1, method="vah", category="low", claims=3, claim_every=5))
    allx = set().union(*(_cells(i) for i in r.trace["injections"]))
    assert len(allx) > len(r.trace["claim"])
    last = r.trace["injections"][-1]["t"]
    assert r.metrics["T_V"] is None or r.metrics["T_V"] >= last
    left = len(r.trace["steps"][max(r.metrics["T_M"], r.metrics["T_V"] or 0)]["unresolved"])
    assert r.metrics["coverage"] == pytest.approx((len(allx) - left) / len(allx))


def test_vah_makes_a_new_initial_call_and_verifiers_in_flight_keep_theirs():
    found = False
    for seed in range(12):
        r = run(
            RunConfig(robots=8, seed=seed, method="vah", category="mixed", claims=2, claim_every=3)
        )
        tr = r.trace
        if len(tr["injections"]) < 2:
            continue
        t2 = tr["injections"][1]["t"]
        calls = [c for c in tr["verifier_calls"] if c["event"] == "initial"]
        before = tr["steps"][t2 - 1]
        e1 = {
            i
            for c in tr["verifier_calls"]
            if c["t"] == t2 and c["event"] == "E1"
            for i in c["robots"]
        }
        flying = [
            i for i, role in enumerate(before["roles"] or []) if role == "Verify" and i not in e1
        ]
        assert calls[0]["t"] == tr["t_H"]
        if len(calls) == 1:  # nobody to ask: every robot verifies (or Holds behind a verifier)
            assert set(before["roles"]) <= {"Verify", "Hold"}
            continue
        assert len(calls) == 2 and calls[1]["t"] == t2
        # verifiers in flight at t2 are left out of the new call (unless the new cells cut
        # their stand-off off) and keep their stand-offs
        kept = [i for i in flying if i not in calls[1]["robots"]]
        after = tr["steps"][t2]
        for i in kept:
            assert after["roles"][i] == "Verify" and after["standoffs"][i] == before["standoffs"][i]
        found = found or bool(kept)
    assert found  # some seed has a verifier in flight at the second claim


def test_validator_flags_a_robot_on_a_later_real_cell():
    r = run(
        RunConfig(
            robots=6,
            seed=1,
            method="oracle",
            category="low",
            claims=3,
            claim_every=5,
            true_fraction=1.0,
        )
    )
    tr = json.loads(json.dumps(r.trace))
    later = tr["injections"][1]
    assert later["real"] and validate_trace(tr) == []
    cell, t = later["real"][0], later["t"] + 1
    tr["steps"][t]["positions"][0] = cell
    kinds = {v.kind for v in validate_trace(tr)}
    assert "real obstacle" in kinds
    tr2 = json.loads(json.dumps(r.trace))
    tr2["injections"][1]["real"].append([0, 0])  # not a cell of its claim
    assert "real cell" in {v.kind for v in validate_trace(tr2)}


def test_cli_run_claims():
    from vah.cli import app

    res = CliRunner().invoke(
        app,
        [
            "run",
            "-n",
            "6",
            "-m",
            "naive",
            "-c",
            "low",
            "-s",
            "1",
            "--claims",
            "3",
            "--claim-every",
            "5",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "repeated claims: K = 3, every T = 5 steps" in res.output
    res = CliRunner().invoke(app, ["run", "-n", "6", "-m", "naive", "-c", "low", "--claims", "0"])
    assert res.exit_code == 2


def test_sweep_fields():
    cfg = ExperimentConfig(claims=3, claim_every=7, workers=1)
    assert "claims" not in dict(run_fields(cfg)) and cfg.settings() == [(0.0, 3, 7)]
    assert cfg.identity()["claims"] == [3] and cfg.identity()["claim_every"] == [7]
    # K = 1: the stored identity of old sweeps
    assert "claims" not in ExperimentConfig(workers=1).identity()


def test_methods_compare_on_one_first_claim():
    inj, rs = run_methods(
        RunConfig(robots=6, seed=3, category="mixed", claims=2, claim_every=4), ["naive", "vah"]
    )
    assert all(
        r.trace["injections"][0]["cells"] == [list(map(int, c)) for c in r.trace["claim"]]
        for r in rs
    )
    assert rs[0].trace["t_H"] == rs[1].trace["t_H"] == inj.t_H
