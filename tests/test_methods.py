"""Every method on every category, checked by the independent trace validator."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vah.methods import METHODS
from vah.runner import RunConfig, run, run_methods
from vah.trace import validate_trace
from vah.trace.io import dumps

CATS = ["low", "high", "mixed", "kill"]
ALL = ["nominal", "naive", "verify-min", "verify-all", "rule-vah", "vah"]


def test_all_paper_methods_registered():
    assert set(ALL) <= set(METHODS.names())


def test_every_role_in_a_trace_is_a_role_member():
    # one vocabulary: the methods, the renderer and the trace all use vah.verification.Role
    from vah.verification import Role
    from vah.viz.render import ROLE_ABBREV, ROLE_MEANING

    names = {r.value for r in Role}
    seen: set[str] = set()
    for cat in ("low", "kill"):
        _, rs = run_methods(
            RunConfig(robots=6, seed=2, category=cat, record_plans=False), ALL + ["vah-plus"]
        )
        for r in rs:
            for step in r.trace["steps"]:
                seen.update(x for x in (step.get("roles") or []) if x is not None)
    assert seen and seen <= names, seen - names
    # a label for every role, none for an unknown one
    assert set(ROLE_ABBREV) == set(ROLE_MEANING) == names


@pytest.mark.parametrize("cat", CATS)
@pytest.mark.parametrize("n", [3, 6, 12])
def test_every_method_finishes_validly(cat, n):
    for seed in range(3):
        _, rs = run_methods(RunConfig(robots=n, seed=seed, category=cat, record_plans=False), ALL)
        for r in rs:
            assert validate_trace(r.trace) == [], (r.config.method, validate_trace(r.trace)[:3])
            if r.config.method == "naive" and cat == "kill":
                assert r.status == "infeasible" and r.metrics["soc"] is None
                continue
            assert r.status == "ok", (r.config.method, r.error)
            m = r.metrics
            assert (
                m["T_M"] is not None
                and m["soc"] >= 0
                and m["makespan"] == m["T_M"] - r.trace["t_H"]
            )
            if METHODS.spec(r.config.method).verifies:
                if r.config.method != "vah":
                    # every cell the cover assigned is observed; with enough robots that is all of X
                    th = r.trace["t_H"]
                    assigned = {tuple(c) for x in r.trace["inspectors"] for c in x["cells"]}
                    last = {tuple(c) for c in r.trace["steps"][-1]["unresolved"]}
                    assert not (assigned & last)
                    if assigned >= {tuple(c) for c in r.trace["steps"][th]["unresolved"]}:
                        assert m["coverage"] == 1.0
                else:  # VAH: every mission-relevant cluster is inspected
                    last = {tuple(c) for c in r.trace["steps"][-1]["unresolved"]}
                    for q in r.trace["clusters"]:
                        if q["impact"] == 1:
                            assert not ({tuple(c) for c in q["cells"]} & last)


@pytest.mark.parametrize("method", ALL)
def test_determinism_byte_identical(method):
    a = run(RunConfig(robots=6, seed=11, category="mixed", method=method))
    b = run(RunConfig(robots=6, seed=11, category="mixed", method=method))
    assert dumps(a.trace) == dumps(b.trace)


@settings(max_examples=12, deadline=None)
@given(
    n=st.integers(2, 9),
    seed=st.integers(0, 10_000),
    cat=st.sampled_from(CATS),
    method=st.sampled_from(ALL),
)
def test_simulator_invariants_property(n, seed, cat, method):
    r = run(RunConfig(robots=n, seed=seed, category=cat, method=method, record_plans=False))
    assert validate_trace(r.trace) == []
    assert r.status in ("ok", "infeasible")
    if r.status == "ok":
        assert all(r.trace["steps"][-1]["delivered"])


def test_verify_min_waiters_do_not_move_before_verification():
    for seed in range(6):
        r = run(
            RunConfig(
                robots=12, seed=seed, category="high", method="verify-min", record_plans=False
            )
        )
        steps, th = r.trace["steps"], r.trace["t_H"]
        inspectors = {x["robot"] for x in r.trace["inspectors"]}
        waiters = [i for i in range(12) if i not in inspectors and not steps[th]["delivered"][i]]
        cells = {tuple(c) for x in r.trace["inspectors"] for c in x["cells"]}
        done = next(s["t"] for s in steps[th:] if not (cells & {tuple(c) for c in s["unresolved"]}))
        for s in steps[th + 1 : done + 1]:
            for i in waiters:
                assert s["positions"][i] == steps[th]["positions"][i]


def test_rule_vah_roles_never_change():
    for seed in range(5):
        r = run(
            RunConfig(robots=9, seed=seed, category="mixed", method="rule-vah", record_plans=False)
        )
        th = r.trace["t_H"]
        first = r.trace["steps"][th]["roles"]
        assert first is not None and set(first) - {None} <= {"Verify", "Hold", "Adapt", "Stop"}
        for s in r.trace["steps"][th:]:
            assert s["roles"] == first


def test_naive_never_enters_the_claim():
    for seed in range(8):
        r = run(
            RunConfig(robots=12, seed=seed, category="high", method="naive", record_plans=False)
        )
        X = {tuple(c) for c in r.trace["claim"]}
        for s in r.trace["steps"][r.trace["t_H"] :]:
            assert not ({tuple(p) for p in s["positions"]} & X)


def test_vah_events_and_calls():
    seen = {"E0": 0, "E1": 0, "E2": 0, "E3": 0}
    for cat in CATS:
        for seed in range(4):
            r = run(RunConfig(robots=9, seed=seed, category=cat, method="vah"))
            calls = r.trace["verifier_calls"]
            assert calls[0]["event"] == "initial" and calls[0]["robots"] == list(range(9))
            assert all(c["valid"] for c in calls)
            for s in r.trace["steps"]:
                for e in s["events"]:
                    if e["type"] in seen:
                        seen[e["type"]] += 1
                    if e["type"] == "E1":  # V is called for that verifier, who Adapts
                        i = e["robots"][0]
                        c = [
                            c
                            for c in calls
                            if c["event"] == "E1" and c["t"] == s["t"] and c["robots"] == [i]
                        ]
                        assert c and c[0]["answer"]["assignments"][0]["role"] == "Adapt"
                    if e["type"] == "E2":
                        # E3 may follow at once
                        assert s["roles"][e["robots"][0]] in (
                            "Idle",
                            "Rest",
                            "Verify",
                        )
            json.dumps(r.trace)
    assert all(v > 0 for v in seen.values()), seen


def test_hold_keeps_trusted_trajectory():
    """A Hold robot whose claim is resolved in time follows its nominal path exactly."""
    checked = 0
    for seed in range(10):
        r = run(RunConfig(robots=12, seed=seed, category="low", method="vah", record_plans=False))
        th, steps = r.trace["t_H"], r.trace["steps"]
        nom = run(
            RunConfig(robots=12, seed=seed, category="low", method="nominal", record_plans=False)
        ).trace["steps"]
        for i in range(12):
            roles = [s["roles"][i] for s in steps[th:] if s["roles"]]
            if roles and all(x in ("Hold", "Idle") for x in roles) and roles[0] == "Hold":
                waits = [
                    e
                    for s in steps
                    for e in s["events"]
                    if e["type"] == "guard_wait" and e["robot"] == i
                ]
                if not waits:
                    mine = [s["positions"][i] for s in steps[th:]]
                    ref = [s["positions"][i] for s in nom[th:]]
                    k = min(len(mine), len(ref))
                    assert mine[:k] == ref[:k]
                    checked += 1
    assert checked > 10


def test_vah_cheaper_than_every_verification_baseline_on_a_small_sweep():
    """The paper's headline (Results): VAH's SOC lies below every verification-first
    baseline's under Low, High and Mixed claims."""
    base = ["verify-min", "verify-all", "rule-vah"]
    for cat in ("low", "high", "mixed"):
        soc = {m: 0 for m in [*base, "vah"]}
        for seed in range(4):
            _, rs = run_methods(
                RunConfig(robots=6, seed=500 + seed, category=cat, record_plans=False),
                [*base, "vah"],
            )
            for r in rs:
                soc[r.config.method] += r.metrics["soc"]
        assert soc["vah"] < min(soc[m] for m in base), (cat, soc)


def test_kept_reservation_table_answers_as_a_fresh_one():
    """`Fleet.table` keeps one table across steps (whole trajectories, past included):
    every answer for times >= t equals a table built from every robot's `reserved`
    suffix from t, at every step of a VAH run with ghosts and lazy replans."""
    import random

    from vah.methods.vah import VAH
    from vah.planning import ReservationTable

    checked = []

    class Checked(VAH):
        def update(self, fleet, seen):
            super().update(fleet, seen)
            kept = fleet.table()
            fresh = ReservationTable(fleet.grid.size)
            fresh.set_floor(fleet.t)
            for j in range(fleet.n):
                fresh.reserve(fleet.reserved(j))
            rnd = random.Random(fleet.t)
            cells = {c for j in range(fleet.n) for c in fleet.reserved(j).cells}
            cells |= set(rnd.sample(range(fleet.grid.size), 100))
            t = fleet.t
            assert kept.horizon_end == fresh.horizon_end
            assert set(kept.held) == set(fresh.held)
            for c in cells:
                assert kept.can_end(c, t) == fresh.can_end(c, t)
                for tau in range(t, t + 12):
                    assert kept.vertex_free(c, tau) == fresh.vertex_free(c, tau)
                    for b in fleet.grid.neighbours[c]:
                        assert kept.move_free(c, b, tau) == fresh.move_free(c, b, tau)
            checked.append(t)

    METHODS.register("vah-table-check", "test: VAH checking its kept table", Checked)
    try:
        for cat, seed in (("high", 9), ("mixed", 2)):
            res = run(RunConfig(robots=12, category=cat, seed=seed, method="vah-table-check"))
            assert res.status == "ok"
            assert validate_trace(res.trace) == []
    finally:
        METHODS._specs.pop("vah-table-check", None)
    assert len(checked) > 50
