"""The LLM verification module against the fake chat-completions server.

Every kind of bad answer is repaired (the problems go back to the model) or falls
back to the deterministic module, and is counted; nothing invalid is returned;
and no verifier request ever carries the operator's message.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from vah.claims.llm_operator import make_llm_operator
from vah.claims.operator import TEMPLATES, compose_message
from vah.errors import CassetteMiss, VerificationError
from vah.llm import LLMConfig, LLMHTTPError, LLMTimeout, ScriptedBackend, read_cassette
from vah.llm.fake_server import FakeChatServer, Reply
from vah.verification import (
    ClusterInfo,
    DeterministicVerifier,
    RobotInfo,
    StandoffInfo,
    VAnswer,
    VInput,
    validate,
)
from vah.verification.llm import SYSTEM_PROMPT, LLMVerifier, make_llm_verifier
from vah.world import parse_map


def robot(i, pos, traj, K, delivered=False, role=None):
    return RobotInfo(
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
    )


def initial_record() -> VInput:
    """Cluster 0 (I=1) at [5, 2] on robots 0 and 2's trusted paths; cluster 1 (I=0) at [9, 9]."""
    return VInput(
        t=5,
        event="initial",
        rho=2,
        claim=[(5, 2), (9, 9)],
        observed=[],
        clusters=[
            ClusterInfo(id=0, impact=1, cells=[(5, 2)], unresolved=[(5, 2)]),
            ClusterInfo(id=1, impact=0, cells=[(9, 9)], unresolved=[(9, 9)]),
        ],
        robots=[
            robot(0, (1, 2), [(x, 2) for x in range(1, 9)], K=4),
            robot(1, (5, 6), [(5, 6), (5, 7), (5, 8)], K=None),
            robot(2, (5, 10), [(5, y) for y in range(10, -1, -1)], K=8),
        ],
        scans=[],
        standoffs=[
            StandoffInfo(cell=(3, 2), visible=[(5, 2)], reach={0: 2, 1: 6, 2: 8}),
            StandoffInfo(cell=(5, 4), visible=[(5, 2)], reach={1: 2, 2: 6}),
            StandoffInfo(cell=(8, 8), visible=[(9, 9)], reach={1: 4}),
        ],
        update=[0, 1, 2],
    )


def a(robot_id, role, standoff=None, watch=()):
    return {
        "robot": robot_id,
        "role": role,
        "standoff": list(standoff) if standoff else None,
        "watch": [list(c) for c in watch],
    }


def answer(*assignments, **kw):
    return {"assignments": list(assignments), "notes": [], "split_clusters": [], **kw}


# robot 1 inspects from [5, 4] (T = 2): differs from the deterministic choice (robot 0 at [3, 2])
VALID = answer(a(0, "Hold"), a(1, "Verify", (5, 4), [(5, 2)]), a(2, "Hold"))

BAD = {
    "invalid_json": (Reply.ok('{"assignments": [{"robot": 0, "role": "Hold"},'), "not valid JSON"),
    "prose_no_json": (Reply.ok("Robot 1 should verify the claim."), "no JSON object"),
    "wrong_schema": (
        Reply.json({"assignments": [{"robot": 0, "role": "Inspect"}]}),
        "does not follow the answer schema",
    ),
    "extra_field": (Reply.json({"roles": []}), "does not follow the answer schema"),
    "unknown_robot": (
        Reply.json(answer(*VALID["assignments"], a(7, "Hold"))),
        "[unknown_robot] robot 7",
    ),
    "rest_outside_close": (
        Reply.json(answer(a(0, "Hold"), a(1, "Verify", (5, 4), [(5, 2)]), a(2, "Rest"))),
        "[rest_outside_close] robot 2",
    ),
    "duplicate_standoff": (
        Reply.json(
            answer(a(0, "Hold"), a(1, "Verify", (5, 4), [(5, 2)]), a(2, "Verify", (5, 4), [(5, 2)]))
        ),
        "[duplicate_standoff] robot 2",
    ),
    "unreachable_standoff": (
        Reply.json(answer(a(0, "Verify", (5, 4), [(5, 2)]), a(1, "Hold"), a(2, "Hold"))),
        "[unreachable_standoff] robot 0",
    ),
    "invisible_watch": (
        Reply.json(answer(a(0, "Adapt"), a(1, "Verify", (8, 8), [(5, 2)]), a(2, "Hold"))),
        "[invisible_watch] robot 1",
    ),
    "missing_dedicated_verifier": (
        Reply.json(answer(a(0, "Hold"), a(1, "Hold"), a(2, "Hold"))),
        "[missing_dedicated_verifier]",
    ),
    "hold_timing": (
        Reply.json(answer(a(0, "Hold"), a(1, "Hold"), a(2, "Verify", (3, 2), [(5, 2)]))),
        "[hold_timing] robot 0",
    ),
    "empty_content": (Reply.empty(reasoning="I think robot 1 should go."), "answer was empty"),
    "length_finish": (Reply.length('{"assignments": [{"robot": 0, "ro'), "token limit"),
    "fenced_then_wrong": (
        Reply.ok("```json\n" + json.dumps(answer(a(0, "Hold"))) + "\n```"),
        "[missing_robot] robot 1",
    ),
}


def cfg_for(url, **kw) -> LLMConfig:
    return LLMConfig(
        **{"base_url": url, "model": "fake-model", "timeout": 0.3, "max_retries": 1, **kw}
    )


def test_the_scripted_valid_answer_is_valid_and_not_the_deterministic_one():
    rec = initial_record()
    assert validate(rec, VAnswer.model_validate(VALID)) == []
    assert DeterministicVerifier().assign(rec) != VAnswer.model_validate(VALID)


def test_valid_answer_is_returned_from_one_fresh_prompt():
    rec = initial_record()
    srv = FakeChatServer(
        [Reply.ok("Here you go:\n```json\n" + json.dumps(VALID) + "\n```", reasoning="T is 2")]
    )
    with srv as url:
        v = make_llm_verifier(cfg_for(url))
        got = v.assign(rec)
    assert got == VAnswer.model_validate(VALID)
    (body,) = srv.requests
    assert [m["role"] for m in body["messages"]] == ["system", "user"]
    assert body["messages"][0]["content"] == SYSTEM_PROMPT
    assert body["messages"][1]["content"].endswith(rec.to_json())
    fmt = body["response_format"]
    assert (
        fmt["type"] == "json_schema" and fmt["json_schema"]["schema"] == VAnswer.model_json_schema()
    )
    m = v.metrics()
    assert (m["llm_calls"], m["llm_attempts"], m["llm_invalid_answers"], m["llm_fallbacks"]) == (
        1,
        1,
        0,
        0,
    )
    assert m["llm_total_tokens"] > 0 and m["llm_latency_s"] > 0
    # the runner copies ``V.stats`` (a dict) into the trace; the sweep's columns are these names
    assert isinstance(v.stats, dict) and v.stats == m
    assert {
        "llm_calls",
        "llm_attempts",
        "llm_invalid_answers",
        "llm_fallbacks",
        "tokens",
        "latency",
    } <= set(m)
    assert m["tokens"] == m["llm_total_tokens"]
    assert v.calls[0]["fallback"] is False


@pytest.mark.parametrize("kind", sorted(BAD))
def test_each_bad_answer_is_repaired_and_counted(kind):
    bad, problem = BAD[kind]
    srv = FakeChatServer([bad, Reply.json(VALID)])
    with srv as url:
        v = LLMVerifier(cfg_for(url))
        got = v.assign(initial_record())
    assert got == VAnswer.model_validate(VALID)
    assert (
        v.counters.calls,
        v.counters.attempts,
        v.counters.invalid_answers,
        v.counters.fallbacks,
    ) == (1, 2, 1, 0)
    repair = srv.requests[1]["messages"]
    assert [m["role"] for m in repair] == ["system", "user", "assistant", "user"]
    assert repair[:2] == srv.requests[0]["messages"]
    assert problem in repair[3]["content"], repair[3]["content"]
    assert v.calls[0]["rejected"] and v.calls[0]["attempts"] == 2


@pytest.mark.parametrize("kind", ["invalid_json", "hold_timing", "empty_content", "length_finish"])
def test_each_bad_answer_falls_back_after_the_attempts_and_is_counted(kind):
    bad, _ = BAD[kind]
    srv = FakeChatServer(default=bad)
    with srv as url:
        v = LLMVerifier(cfg_for(url))
        got = v.assign(initial_record())
    assert got == DeterministicVerifier().assign(initial_record())
    assert (
        v.counters.calls,
        v.counters.attempts,
        v.counters.invalid_answers,
        v.counters.fallbacks,
    ) == (1, 3, 3, 1)
    assert len(srv.requests) == 3 and v.calls[0]["fallback"] is True


def test_on_invalid_fail_raises_verification_error():
    srv = FakeChatServer(default=BAD["hold_timing"][0])
    with srv as url:
        v = LLMVerifier(cfg_for(url, on_invalid="fail", max_attempts=2))
        with pytest.raises(VerificationError) as info:
            v.assign(initial_record())
    assert any("hold_timing" in p for p in info.value.violations) and v.counters.fallbacks == 0
    assert len(srv.requests) == 2


@pytest.mark.parametrize(
    ("replies", "error", "timeout"),
    [
        ([Reply.error(500), Reply.error(500)], LLMHTTPError, 0.3),
        ([Reply.slow(2.0), Reply.slow(2.0)], LLMTimeout, 0.15),
    ],
    ids=["http_500", "timeout"],
)
def test_transport_failures_fall_back_without_repair(replies, error, timeout):
    srv = FakeChatServer(replies)
    with srv as url:
        v = LLMVerifier(cfg_for(url, timeout=timeout))
        got = v.assign(initial_record())
        assert got == DeterministicVerifier().assign(initial_record())
        # first try and the client's one retry; the repair loop adds none
        assert len(srv.requests) == 2
        assert (
            v.counters.attempts,
            v.counters.transport_errors,
            v.counters.invalid_answers,
            v.counters.fallbacks,
        ) == (1, 1, 0, 1)
        srv.push(*replies)
        with pytest.raises(error):
            LLMVerifier(cfg_for(url, timeout=timeout, on_invalid="fail")).assign(initial_record())


def test_transport_failure_then_success_is_retried_by_the_client():
    srv = FakeChatServer([Reply.error(500), Reply.json(VALID)])
    with srv as url:
        v = LLMVerifier(cfg_for(url))
        assert v.assign(initial_record()) == VAnswer.model_validate(VALID)
    assert v.counters.attempts == 1 and v.counters.transport_errors == 0


def test_rest_is_accepted_at_the_close_event():
    base = initial_record()
    robots = list(base.robots)
    robots[1] = robot(1, (5, 8), [(5, 8)], K=None, delivered=True, role="Hold")
    rec = base.model_copy(update={"event": "E3", "update": [1], "robots": robots})
    v = LLMVerifier(LLMConfig(), ScriptedBackend([json.dumps(answer(a(1, "Rest")))]))
    assert v.assign(rec).assignments[0].role == "Rest" and v.counters.invalid_answers == 0


def test_every_call_is_a_fresh_prompt():
    rec = initial_record()
    backend = ScriptedBackend(["nope", json.dumps(VALID), json.dumps(VALID)])
    v = LLMVerifier(LLMConfig(), backend)
    v.assign(rec)
    v.assign(rec)
    assert [len(r.messages) for r in backend.requests] == [2, 4, 2]
    assert [r.attempt for r in backend.requests] == [1, 2, 1]
    assert v.counters.calls == 2 and v.counters.attempts == 3


def test_record_then_replay_reproduces_the_calls_without_a_server(tmp_path):
    cassette = tmp_path / "v.jsonl"
    srv = FakeChatServer(
        [BAD["hold_timing"][0], Reply.json(VALID), Reply.error(500), Reply.error(500)]
    )
    with srv as url:
        rec_v = LLMVerifier(cfg_for(url, mode="record", cassette=cassette))
        first = [
            rec_v.assign(initial_record()),
            rec_v.assign(initial_record().model_copy(update={"t": 6})),
        ]
    assert len(read_cassette(cassette)) == 3
    play = LLMVerifier(cfg_for(url, mode="replay", cassette=cassette))
    again = [
        play.assign(initial_record()),
        play.assign(initial_record().model_copy(update={"t": 6})),
    ]
    assert again == first and first[1] == DeterministicVerifier().assign(initial_record())
    assert play.metrics() == rec_v.metrics()
    with pytest.raises(CassetteMiss):  # a miss is an error, never a fallback or a live call
        play.assign(initial_record().model_copy(update={"t": 7}))


MAP = "type octile\nheight 12\nwidth 12\nmap\n" + "\n".join(["." * 12] * 12) + "\n"


def test_the_operator_message_never_reaches_the_verifier():
    """Operator and verifier share one server; every verifier request body is inspected."""
    grid = parse_map(MAP)

    def script(body):
        system = body["messages"][0]["content"]
        if system == SYSTEM_PROMPT:
            return Reply.json(VALID)
        cells = sorted({(x, y) for x, y in ((5, 2), (9, 9))})
        return Reply.json(
            {"decision": "accept", "cells": [{"x": x, "y": y} for x, y in cells], "reason": "ok"}
        )

    srv = FakeChatServer(script)
    messages = []
    with srv as url:
        cfg = cfg_for(url)
        op = make_llm_operator(cfg)
        for seed in range(30):  # until every template has been used
            _, msg = compose_message(
                grid, [grid.id((5, 2)), grid.id((9, 9))], np.random.default_rng(seed)
            )
            if msg in messages:
                continue
            messages.append(msg)
            res = op.receive(grid, msg)
            assert res.accepted
            claim = sorted(grid.cell(c) for c in res.cells)
            rec = initial_record().model_copy(update={"claim": claim})
            v = LLMVerifier(cfg)
            v.assign(rec)
            v.assign(rec.model_copy(update={"event": "E1", "update": [1]}))
    assert len(messages) == len(TEMPLATES)
    verifier_bodies = [b for b in srv.requests if b["messages"][0]["content"] == SYSTEM_PROMPT]
    operator_bodies = [b for b in srv.requests if b["messages"][0]["content"] != SYSTEM_PROMPT]
    assert len(verifier_bodies) >= 2 * len(TEMPLATES) and len(operator_bodies) == len(TEMPLATES)
    # phrases of every template (the text around the cell list) and every message
    phrases = [
        p.strip() for t in TEMPLATES.values() for p in t.split("{cells}") if len(p.strip()) > 15
    ]
    phrases += [s.strip() for m in messages for s in m.split(".") if len(s.strip()) > 15]
    for body in verifier_bodies:
        text = json.dumps(body, ensure_ascii=False)
        for msg in messages:
            assert msg not in text
        for p in phrases:
            assert p not in text, p
    for body, msg in zip(operator_bodies, messages, strict=True):  # the check is not vacuous
        assert msg in json.dumps(body, ensure_ascii=False)
