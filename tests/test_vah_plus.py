"""vah-plus (issue 15 part 5): its rules, its module, and full runs checked by the trace
validator."""

from __future__ import annotations

import json

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vah.errors import ClaimError, RegistryError
from vah.llm import LLMConfig, ScriptedBackend
from vah.methods import METHODS
from vah.runner import RunConfig, run, run_methods
from vah.trace import validate_trace
from vah.trace.io import dumps
from vah.verification import (
    VERIFIERS,
    ClusterInfo,
    DeterministicVerifier,
    PlusInput,
    PlusRobotInfo,
    PlusVerifier,
    StandoffInfo,
    VAnswer,
    validate,
    validate_plus,
)
from vah.verification.llm import LLMVerifier
from vah.verification.plus import plus_prompt


def _on_real(trace: dict) -> list[tuple[int, int]]:
    real = {tuple(c) for c in trace["real"]}
    return [
        (s["t"], i)
        for s in trace["steps"][trace["t_H"] :]
        for i, p in enumerate(s["positions"])
        if tuple(p) in real
    ]


def test_registered_with_did_you_mean():
    assert "vah-plus" in METHODS.names() and METHODS.spec("vah-plus").verifies
    assert "deterministic-plus" in VERIFIERS.names()
    with pytest.raises(RegistryError, match="did you mean 'vah-plus'"):
        METHODS.spec("vah-plsu")


# -- rules -------------------------------------------------------------------------------------
def robot(i, pos, traj, K, sees_first=None, delivered=False, role=None, **kw):
    return PlusRobotInfo(
        id=i,
        position=pos,
        pickup=(0, 0),
        dropoff=traj[-1],
        carrying=True,
        delivered=delivered,
        role=role,
        trajectory=traj,
        K=K,
        blocked=False,
        sees_first=sees_first,
        **kw,
    )


def record(sees0=3, sees2=7, prior=0.0, event="initial") -> PlusInput:
    """Cluster 0 (I=1) at [5, 2] on robots 0 and 2's paths; cluster 1 (I=0) at [9, 9]."""
    return PlusInput(
        t=5,
        event=event,
        rho=2,
        claim=[(5, 2), (9, 9)],
        observed=[],
        clusters=[
            ClusterInfo(id=0, impact=1, cells=[(5, 2)], unresolved=[(5, 2)]),
            ClusterInfo(id=1, impact=0, cells=[(9, 9)], unresolved=[(9, 9)]),
        ],
        robots=[
            robot(
                0,
                (1, 2),
                [(x, 2) for x in range(1, 9)],
                K=4,
                sees_first=sees0,
                cluster=0,
                crossing=1,
                adapt_cost=6,
                late_cost=4,
            ),
            robot(1, (5, 6), [(5, 6), (5, 7), (5, 8)], K=None),
            robot(
                2,
                (5, 10),
                [(5, y) for y in range(10, -1, -1)],
                K=8,
                sees_first=sees2,
                cluster=0,
                crossing=1,
                adapt_cost=2,
                late_cost=10,
            ),
        ],
        scans=[],
        standoffs=[
            StandoffInfo(cell=(3, 2), visible=[(5, 2)], reach={0: 2, 1: 6, 2: 8}),
            StandoffInfo(cell=(5, 4), visible=[(5, 2)], reach={1: 2, 2: 6}, excess={1: 1}),
            StandoffInfo(cell=(8, 8), visible=[(9, 9)], reach={1: 4}),
        ],
        update=[0, 1, 2],
        prior=prior,
    )


def ans(*roles):
    return VAnswer.model_validate(
        {
            "assignments": [
                {
                    "robot": i,
                    "role": r[0],
                    "standoff": list(r[1]) if len(r) > 1 else None,
                    "watch": [list(c) for c in r[2]] if len(r) > 2 else [],
                }
                for i, r in enumerate(roles)
            ]
        }
    )


def test_hold_by_own_sight_needs_no_verifier():
    everyone_holds = ans(("Hold",), ("Hold",), ("Hold",))
    assert validate_plus(record(), everyone_holds) == []
    codes = {v.code for v in validate(record(), everyone_holds)}
    assert "missing_dedicated_verifier" in codes  # VAH's rule, dropped by vah-plus


def test_hold_without_sight_needs_a_verifier_in_time():
    rec = record(sees0=None)
    holds = ans(("Hold",), ("Hold",), ("Hold",))
    codes = [v.code for v in validate_plus(rec, holds)]
    assert "hold_unobserved" in codes and "unobserved_cluster" in codes
    # robot 1 watches [5, 2] from [5, 4] after 2 steps < K_0 = 4: robot 0 may Hold (per-cluster
    # timing)
    assert validate_plus(rec, ans(("Hold",), ("Verify", (5, 4), [(5, 2)]), ("Hold",))) == []
    # a verifier arriving after K_0 does not cover it
    late = rec.model_copy(
        update={
            "standoffs": [
                s.model_copy(update={"reach": {1: 5}}) if s.cell == (5, 4) else s
                for s in rec.standoffs
            ]
        }
    )
    assert "hold_unobserved" in [
        v.code for v in validate_plus(late, ans(("Hold",), ("Verify", (5, 4), [(5, 2)]), ("Hold",)))
    ]
    # Adapt is always allowed
    assert validate_plus(rec, ans(("Adapt",), ("Verify", (5, 4), [(5, 2)]), ("Hold",))) == []


def test_every_vah_valid_answer_is_plus_valid():
    rec = record()
    for answer in (
        DeterministicVerifier().assign(rec),
        ans(("Hold",), ("Verify", (5, 4), [(5, 2)]), ("Hold",)),
    ):
        assert validate(rec, answer) == []
        assert validate_plus(rec, answer) == []


def test_structural_rules_still_apply():
    codes = {
        v.code
        for v in validate_plus(record(), ans(("Rest",), ("Verify", (8, 8), [(5, 2)]), ("Hold",)))
    }
    assert {"rest_outside_close", "invisible_watch"} <= codes
    # I(q) = 0 clusters wait for the close, on the real event too
    r = record(prior=0.5, event="real")
    assert "deferred_cluster" in {
        v.code for v in validate_plus(r, ans(("Hold",), ("Verify", (8, 8), [(9, 9)]), ("Hold",)))
    }


def test_module_prices_hold_against_adapt():
    # prior 0: every robot Holds, nobody is sent
    a0 = PlusVerifier().assign(record())
    assert [x.role for x in a0.assignments] == ["Hold", "Hold", "Hold"]
    # prior 0.5: robot 2 (late 10 vs adapt 2) Adapts unless a verifier pays; robot 0 (late 4 vs
    # adapt 6) Holds
    rec = record(prior=0.5)
    a1 = PlusVerifier().assign(rec)
    assert validate_plus(rec, a1) == []
    roles = {x.robot: x.role for x in a1.assignments}
    assert roles[0] == "Hold"
    # robot 1 verifies from [5, 4] (excess 1, arrives after 2 steps, before robot 2 sees it at 7):
    # it saves min(0.5 * 10, 0.5 * 2) = 1 for robot 2 and 2 for robot 0 (arrives before its sight at
    # 3)
    assert roles[1] == "Verify" and roles[2] == "Hold"


# -- full runs ----------------------------------------------------------------------------------
@pytest.mark.parametrize("cat", ["low", "high", "mixed", "kill"])
def test_p0_moves_are_nominal(cat):
    """With every claim false the prior stays 0: every robot Holds its trusted plan until T_M."""
    for seed in range(3):
        _, (nom, plus) = run_methods(
            RunConfig(robots=8, seed=seed, category=cat, record_plans=False),
            ["nominal", "vah-plus"],
        )
        assert plus.status == "ok" and validate_trace(plus.trace) == []
        assert plus.metrics["excess"] == 0
        assert plus.metrics["moves"] == nom.metrics["moves"]
        last = {tuple(c) for c in plus.trace["steps"][-1]["unresolved"]}
        for q in plus.trace["clusters"]:
            if q["impact"] == 1:
                assert not ({tuple(c) for c in q["cells"]} & last)
        assert all(c["valid"] for c in plus.trace["verifier_calls"])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    cat=st.sampled_from(["low", "high", "mixed", "kill"]),
    p=st.sampled_from([0.25, 0.5, 1.0]),
    n=st.integers(2, 9),
)
def test_property_safe_with_true_claims(seed, cat, p, n):
    """Whatever is real: no robot ever on a real obstacle, never in an unresolved claimed cell
    (the validator), every job delivered, every answer of V valid under vah-plus's rules."""
    cfg = RunConfig(
        robots=n, seed=seed, category=cat, true_fraction=p, record_plans=False, method="vah-plus"
    )
    try:
        r = run(cfg)
    except ClaimError:
        assume(False)
        return
    assert validate_trace(r.trace) == [], validate_trace(r.trace)[:3]
    assert _on_real(r.trace) == []
    assert r.status == "ok", r.error
    assert all(r.trace["steps"][-1]["delivered"])
    assert r.trace["counters"].get("invalid_answers", 0) == 0


def test_real_event_reassigns_with_a_prior():
    cfg = RunConfig(robots=8, seed=1, category="high", true_fraction=0.5, method="vah-plus")
    r = run(cfg)
    assert r.status == "ok" and validate_trace(r.trace) == [] and _on_real(r.trace) == []
    calls = [c for c in r.trace["verifier_calls"] if c["event"] == "real"]
    assert calls and all(c["valid"] for c in calls)
    assert all(c["input"]["prior"] > 0 and c["input"]["real_observed"] for c in calls)
    assert any(e["type"] == "real_observed" for s in r.trace["steps"] for e in s["events"])


@pytest.mark.parametrize("p", [0.0, 0.5])
def test_determinism_byte_identical(p):
    cfg = RunConfig(robots=6, seed=11, category="mixed", method="vah-plus", true_fraction=p)
    assert dumps(run(cfg).trace) == dumps(run(cfg).trace)


def _plus_llm(answer_fn):
    """A scripted chat model: ``answer_fn`` maps the request's record (JSON) to a reply."""

    def reply(request):
        rec = json.loads(request.messages[1]["content"].split("\n", 1)[1])  # the record turn
        return answer_fn(rec)

    return LLMVerifier(LLMConfig(), ScriptedBackend(reply))


def test_llm_module_drives_vah_plus():
    """The LLM module under vah-plus's prompt: a model answering as deterministic-plus gives its
    run."""
    cfg = RunConfig(robots=6, seed=3, category="high", true_fraction=0.5, method="vah-plus")
    base = run(cfg)

    def as_plus(rec):
        return PlusVerifier().assign(PlusInput.model_validate(rec)).model_dump_json()

    llm = _plus_llm(as_plus)
    r = run(cfg, verifier=llm)
    assert r.status == "ok" and validate_trace(r.trace) == []
    assert [s["positions"] for s in r.trace["steps"]] == [
        s["positions"] for s in base.trace["steps"]
    ]
    assert r.trace["llm"]["llm_calls"] == len(r.trace["verifier_calls"]) > 0
    assert r.trace["llm"]["llm_fallbacks"] == 0
    assert all(c["module"] == "llm" and c["valid"] for c in r.trace["verifier_calls"])


def test_llm_garbage_falls_back_to_deterministic_plus():
    cfg = RunConfig(robots=6, seed=3, category="high", true_fraction=0.5, method="vah-plus")
    base = run(cfg)
    r = run(cfg, verifier=_plus_llm(lambda rec: "no idea"))
    assert r.status == "ok" and validate_trace(r.trace) == []
    assert [s["positions"] for s in r.trace["steps"]] == [
        s["positions"] for s in base.trace["steps"]
    ]
    assert r.trace["llm"]["llm_fallbacks"] == len(r.trace["verifier_calls"]) > 0


def test_plus_prompt_states_its_rules():
    p = plus_prompt()
    assert "Timing is per cluster" in p and "late_cost" in p and "Adapt is always allowed" in p
    assert "every unresolved cluster with impact 1 gets a dedicated verifier" not in p


def test_a_close_verifier_rests_after_its_watch_and_the_claim_is_covered():
    """Regression: an idle robot sent at the close resumes as Adapt (rests where it stands), so the
    next close call can send it again; answering Hold had left it neither idle nor verifying."""
    r = run(
        RunConfig(
            robots=3,
            seed=123762613367529327,
            category="mixed",
            method="vah-plus",
            true_fraction=0.5,
        )
    )
    assert r.status == "ok" and validate_trace(r.trace) == []
    assert r.metrics["coverage"] == 1.0 and r.trace["steps"][-1]["unresolved"] == []
    e1 = [c for c in r.trace["verifier_calls"] if c["event"] == "E1"]
    assert e1 and all(
        a["role"] == "Adapt"
        for c in e1
        for a in c["answer"]["assignments"]
        if c["input"]["robots"][a["robot"]]["delivered"]
    )


def test_retry_may_reroute_a_close_verifier():
    """Regression (found by the p = 1 sweep): an idle robot sent at the close that fails to plan
    goes back to V (retry); its new stand-off re-routes the close's dispatch and is accepted."""
    rec = record(event="retry").model_copy(update={"update": [1]})
    rec = rec.model_copy(
        update={
            "robots": [
                r.model_copy(
                    update={
                        "delivered": True,
                        "role": "Verify",
                        "standoff": (8, 8),
                        "watch": [(9, 9)],
                    }
                )
                if r.id == 1
                else r
                for r in rec.robots
            ]
        }
    )
    again = VAnswer.model_validate(
        {"assignments": [{"robot": 1, "role": "Verify", "standoff": [5, 4], "watch": [[5, 2]]}]}
    )
    assert validate(rec, again) == []  # VAH's rules allow the re-route too
    assert validate_plus(rec, again) == []
    fresh = rec.model_copy(
        update={
            "robots": [
                r.model_copy(update={"role": "Idle"}) if r.id == 1 else r for r in rec.robots
            ]
        }
    )
    assert "idle_dispatched" in {v.code for v in validate_plus(fresh, again)}
    # the run that found it (reserving lazy robots' provisional detours, as before ghost
    # reservations)
    cfg = RunConfig(
        robots=12,
        seed=3883736351403208502,
        category="high",
        method="vah-plus",
        true_fraction=1.0,
        record_plans=False,
    )
    r = run(cfg, ghost=False)
    assert (
        r.status == "ok"
        and validate_trace(r.trace) == []
        and r.trace["counters"].get("verifier_retries", 0) >= 1
    )


def test_repeated_claims_are_handled():
    """K = 3 claims (VAH's on_claim, inherited): a new initial call under vah-plus's rules at each
    later claim; the validator passes over many seeds, p in {0, 0.5}."""
    later = 0
    for seed in range(24):
        cat = ("low", "high", "mixed")[seed % 3]
        p = 0.5 if seed % 2 else 0.0
        r = run(
            RunConfig(
                robots=3 + seed % 4,
                seed=seed,
                method="vah-plus",
                category=cat,
                claims=3,
                claim_every=4,
                true_fraction=p,
                max_steps=600,
                record_plans=False,
            )
        )
        assert r.status == "ok", (seed, r.error)
        assert validate_trace(r.trace) == [], (seed, cat, p)
        assert r.trace["counters"].get("invalid_answers", 0) == 0
        ts = {i["t"] for i in r.trace["injections"][1:]}
        calls = [c for c in r.trace["verifier_calls"] if c["event"] == "initial" and c["t"] in ts]
        assert all("prior" in c["input"] and c["valid"] for c in calls)
        later += len(calls)
    assert later > 0


def test_optional_verifiers_with_robots_that_never_see_or_reach_the_cluster():
    """The priced verifier compares a verifier's arrival with when each robot heading for the
    cluster would see it (``sees_first``, else its K): a robot without sight (sees_first None)
    falls back to K, and one tagged with the cluster but never reaching X (K None) is not
    heading there at all, so no int is ever compared with None."""
    rec = record(sees0=None, sees2=None, prior=0.5)
    rec = rec.model_copy(
        update={
            "robots": [
                *rec.robots,
                robot(
                    3,
                    (2, 9),
                    [(2, 9), (2, 10)],
                    K=None,
                    sees_first=None,
                    cluster=0,
                    crossing=1,
                    adapt_cost=3,
                    late_cost=5,
                ),
            ],
            "update": [0, 1, 2, 3],
        }
    )
    a = PlusVerifier().assign(rec)  # raised TypeError if a None reached `arrive < seen`
    assert validate_plus(rec, a) == []
    roles = {x.robot: x.role for x in a.assignments}
    assert roles[1] == "Verify" and roles[3] in ("Hold", "Adapt")
    # the priced path ran and found a verifier
    assert PlusVerifier()._optional(rec, [], [1, 3]) != []
