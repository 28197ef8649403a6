"""The worst-case attacker (issue 15, part 4): `vah attack`."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from vah.claims import feasible_jobs
from vah.experiments.attack import (
    AttackConfig,
    _Search,
    attack,
    candidate_cells,
    random_claims,
    replay_traces,
)
from vah.trace import validate_trace


@pytest.mark.parametrize(("method", "k"), [("vah", 2), ("naive", 3)])
def test_beats_the_worst_of_200_random_claims_within_its_budget(method, k):
    cfg = AttackConfig(method=method, robots=3, seed=0, cells=k, budget=100)
    res = attack(cfg)
    assert res.evaluated <= cfg.budget
    rand = random_claims(cfg, 200, seed=12345)
    assert len(rand) == 200 and all(len(s.cells) == k for s in rand)
    assert res.best.key >= max(s.key for s in rand)


def test_claims_are_admissible_and_near_paths():
    cfg = AttackConfig(method="vah", robots=3, seed=1, cells=3, budget=40)
    s = _Search(cfg)
    res = s.search()
    pool = set(candidate_cells(s.st))
    assert len(s.seen) == res.evaluated <= 40
    for cells in s.seen:
        assert 1 <= len(cells) <= 3 and set(cells) <= pool and not feasible_jobs(s.st, set(cells))
    assert not pool & set(s.st.pos) and not pool & s.st.pickups and not pool & s.st.dropoffs


def test_deterministic_for_a_seed_and_any_worker_count():
    cfg = AttackConfig(method="vah", robots=3, seed=2, cells=2, budget=24)
    a, b = attack(cfg), attack(cfg)
    assert (a.best, a.top, a.history) == (b.best, b.top, b.history)
    c = attack(cfg.model_copy(update={"workers": 2}))
    assert (c.best, c.top, c.history) == (a.best, a.top, a.history)


def test_exhaustive_when_every_claim_fits():
    cfg = AttackConfig(method="naive", robots=3, seed=0, cells=1, budget=1000)
    s = _Search(cfg)
    res = s.search()
    admissible = [c for c in s.pool if not feasible_jobs(s.st, {c})]
    # sealing cells are not claims
    assert res.exhaustive and res.evaluated == len(admissible) < res.candidates
    assert res.best.key == max(x.key for x in s.seen.values())


def test_worst_claim_replays_with_its_excess():
    cfg = AttackConfig(method="vah", robots=3, seed=0, cells=2, budget=16)
    res = attack(cfg)
    tr, nom = replay_traces(cfg, res.t_H, res.best.cells)
    assert tr["method"] == "vah" and nom["method"] == "nominal"
    assert tr["metrics"]["excess"] == res.best.excess and tr["t_H"] == res.t_H
    assert len(tr["claim"]) == len(res.best.cells)
    assert validate_trace(tr) == [] and validate_trace(nom) == []


def test_cli_attack(tmp_path, capsys):
    from vah.cli import app, main

    out = tmp_path / "att"
    r = CliRunner().invoke(
        app,
        [
            "attack",
            "-m",
            "naive",
            "-n",
            "3",
            "-s",
            "0",
            "--cells",
            "2",
            "--budget",
            "12",
            "--out",
            str(out),
        ],
    )
    assert r.exit_code == 0, r.output
    assert "worst claim:" in r.output and "12 claim(s) simulated of a budget of 12" in r.output
    assert (out / "replay.html").exists() and (out / "naive.json").exists()
    assert main(["attack", "-m", "nominal", "-n", "3", "--budget", "2", "--out", str(out)]) == 2
    assert "nominal ignores every claim" in capsys.readouterr().err


def test_experiment_attack_in_the_report(tmp_path):
    from vah.experiments import ExperimentConfig, ResultsStore, run_sweep
    from vah.experiments.attack import ATTACK_META
    from vah.report import write_report

    cfg = ExperimentConfig(
        robots=(3,),
        categories=("low",),
        methods=("naive", "vah"),
        reps=1,
        workers=1,
        progress=False,
        attack_cells=2,
        attack_budget=6,
    )
    assert "attack_cells" not in cfg.identity() and "attack_budget" not in cfg.identity()
    run_sweep(cfg, tmp_path / "s")
    with ResultsStore(tmp_path / "s") as st:
        stored = st.meta_json(ATTACK_META)
    assert stored["cells"] == [2] and stored["budget"] == 6
    assert [(r["robots"], r["cells"], r["method"]) for r in stored["rows"]] == [
        (3, 2, "naive"),
        (3, 2, "vah"),
    ]
    assert all(r["evaluated"] <= 6 for r in stored["rows"])
    direct = attack(AttackConfig(method="naive", robots=3, seed=0, cells=2, budget=6))
    # the same search as `vah attack`
    assert stored["rows"][0]["worst_excess"] == direct.best.excess
    files = write_report(tmp_path / "s", figures_too=False)
    text = files["report.md"].read_text()
    assert "## Worst-case claims (`--attack`)" in text and "worst-case D_m" in text
    csv = (tmp_path / "s" / "attack.csv").read_text().splitlines()
    assert (
        csv[0].startswith("robots,method,mean_excess")
        and csv[0].endswith(",cells")
        and len(csv) == 3
    )


def test_experiment_attack_several_k_at_chosen_n(tmp_path):
    from vah.experiments import ExperimentConfig, ResultsStore, run_sweep
    from vah.experiments.attack import ATTACK_META
    from vah.report import write_report

    cfg = ExperimentConfig(
        robots=(3, 6),
        categories=("low",),
        methods=("naive",),
        reps=1,
        workers=1,
        progress=False,
        attack_cells=(1, 2),
        attack_budget=4,
        attack_robots=(3,),
    )
    run_sweep(cfg, tmp_path / "s")
    with ResultsStore(tmp_path / "s") as st:
        stored = st.meta_json(ATTACK_META)
    assert stored["cells"] == [1, 2]
    assert [(r["robots"], r["cells"]) for r in stored["rows"]] == [(3, 1), (3, 2)]
    for k, r in zip((1, 2), stored["rows"], strict=True):
        assert (
            r["worst_excess"]
            == attack(AttackConfig(method="naive", robots=3, seed=0, cells=k, budget=4)).best.excess
        )
        assert len(r["claim"]) <= k
    files = write_report(tmp_path / "s")
    assert "figures/attack.png" in files and "figures/attack-wide.pdf" in files
