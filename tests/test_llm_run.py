"""Whole VAH runs with the LLM operator and the LLM verification module over HTTP.

The fake server plays a "perfect model": for a verifier request it parses the input
record from the prompt and answers with the deterministic module's assignment, so a
run through the LLM path must reproduce the deterministic run exactly. Bad answers
and HTTP errors are mixed in to exercise repair and fallback inside real runs.
"""

from __future__ import annotations

import json
import re

import pytest

from vah.claims.llm_operator import SYSTEM_PROMPT as OPERATOR_PROMPT
from vah.claims.llm_operator import make_llm_operator
from vah.claims.operators import OPERATORS
from vah.errors import OperatorError
from vah.llm import LLMConfig
from vah.llm.fake_server import FakeChatServer, Reply
from vah.runner import RunConfig, run
from vah.verification import DeterministicVerifier, VInput
from vah.verification.llm import SYSTEM_PROMPT as VERIFIER_PROMPT
from vah.verification.llm import LLMVerifier

_DET = DeterministicVerifier()
_XY = re.compile(r"\((\d+), (\d+)\)")


def is_verifier(body: dict) -> bool:
    return body["messages"][0]["content"] == VERIFIER_PROMPT


def is_operator(body: dict) -> bool:
    return body["messages"][0]["content"].startswith(OPERATOR_PROMPT.split("{", 1)[0])


def perfect_model(body: dict, refuse: bool = False) -> Reply:
    """The deterministic answer for a verifier request; accept every named cell for an operator
    one."""
    if is_verifier(body):
        record = VInput.model_validate_json(body["messages"][1]["content"].split("\n", 1)[1])
        return Reply.json(_DET.assign(record).model_dump(mode="json"))
    assert is_operator(body)
    if refuse:
        return Reply.json({"decision": "refuse", "cells": [], "reason": "no physical evidence"})
    cells = [{"x": int(x), "y": int(y)} for x, y in _XY.findall(body["messages"][1]["content"])]
    return Reply.json({"decision": "accept", "cells": cells, "reason": "authority"})


def flaky_model(every: int = 3):
    """The perfect model, but every ``every``-th verifier request gets an unusable answer."""
    n = {"v": 0}

    def script(body: dict) -> Reply:
        if is_verifier(body):
            n["v"] += 1
            if n["v"] % every == 0:
                return Reply.ok("I would send robot 0, it is closest.")
        return perfect_model(body)

    return script


def cfg_for(url: str, **kw) -> LLMConfig:
    return LLMConfig(
        **{"base_url": url, "model": "fake-model", "timeout": 2.0, "max_retries": 0, **kw}
    )


@pytest.fixture
def llm_operator(monkeypatch):
    """Register an 'llm' operator for this test only (the registry is restored afterwards)."""
    monkeypatch.setattr(OPERATORS, "_specs", dict(OPERATORS._specs))

    def install(cfg: LLMConfig) -> None:
        OPERATORS._specs.pop("llm", None)  # the test's own copy: re-install with another config
        # the runner passes RunConfig.llm as ``cfg``; the test's own endpoint wins
        OPERATORS.register(
            "llm", "LLM operator (test)", lambda cfg=None, _mine=cfg: make_llm_operator(_mine)
        )

    return install


PAPER = ("soc", "soc_tv", "makespan", "coverage", "T_M", "T_V", "moves", "excess")


def paper(m: dict) -> dict:
    """The paper's metrics only (an LLM run adds its llm_* counters)."""
    return {k: m[k] for k in PAPER}


RUNS = [RunConfig(robots=6, seed=3, method="vah", category=c) for c in ("low", "mixed", "kill")]


@pytest.mark.parametrize("cfg", RUNS, ids=lambda c: c.category)
def test_valid_llm_answers_are_executed_like_the_deterministic_module(cfg):
    base = run(cfg)
    srv = FakeChatServer(perfect_model)
    with srv as url:
        v = LLMVerifier(cfg_for(url))
        res = run(cfg, verifier=v)
    assert res.status == base.status == "ok"
    assert paper(res.metrics) == paper(base.metrics) and res.trace["steps"] == base.trace["steps"]
    calls = v.stats["llm_calls"]
    assert calls >= 1 and len(srv.requests) == calls == v.stats["llm_attempts"]
    assert v.stats["llm_fallbacks"] == 0 and res.trace["llm"] == v.stats
    assert all(len(b["messages"]) == 2 for b in srv.requests)  # a fresh prompt every call


def test_bad_answers_and_http_errors_inside_a_run_are_repaired_or_fall_back():
    cfg = RUNS[1]
    base = run(cfg)
    srv = FakeChatServer(flaky_model(every=2))
    with srv as url:
        v = LLMVerifier(cfg_for(url))
        res = run(cfg, verifier=v)
    st = v.stats
    assert paper(res.metrics) == paper(base.metrics)  # repaired answers are the same valid answers
    assert (
        st["llm_invalid_answers"] >= 1
        and st["llm_attempts"] == st["llm_calls"] + st["llm_invalid_answers"]
    )
    assert st["llm_fallbacks"] == 0
    srv = FakeChatServer(default=Reply.error(500))
    with srv as url:
        v = LLMVerifier(cfg_for(url))
        res = run(cfg, verifier=v)
    # every call fell back to the deterministic module
    assert paper(res.metrics) == paper(base.metrics)
    assert v.stats["llm_fallbacks"] == v.stats["llm_calls"] == v.stats["llm_transport_errors"] >= 1


def test_the_operator_message_never_reaches_the_verifier(llm_operator):
    srv = FakeChatServer(perfect_model)
    with srv as url:
        cfg = cfg_for(url)
        llm_operator(cfg)
        traces = []
        for rc in RUNS:
            res = run(rc.model_copy(update={"operator": "llm"}), verifier=LLMVerifier(cfg))
            assert res.status == "ok" and res.trace["operator"]["accepted"]
            traces.append(res.trace)
    messages = [t["operator"]["message"] for t in traces]
    operator_bodies = [b for b in srv.requests if is_operator(b)]
    verifier_bodies = [b for b in srv.requests if is_verifier(b)]
    assert len(operator_bodies) == len(RUNS) and len(verifier_bodies) >= len(RUNS)
    assert len(operator_bodies) + len(verifier_bodies) == len(srv.requests)
    for body, msg in zip(operator_bodies, messages, strict=True):  # the check below is not vacuous
        assert msg in body["messages"][1]["content"]
    sentences = [s.strip() for m in messages for s in re.split(r"[.:]", m) if len(s.strip()) > 12]
    for body in verifier_bodies:
        text = json.dumps(body, ensure_ascii=False)
        for msg in messages:
            assert msg not in text
        for s in sentences:
            assert s not in text, s


def test_an_llm_refusal_makes_the_repetition_unsuccessful(llm_operator):
    with FakeChatServer(lambda body: perfect_model(body, refuse=True)) as url:
        llm_operator(cfg_for(url))
        with pytest.raises(OperatorError, match="no physical evidence"):
            run(RUNS[0].model_copy(update={"operator": "llm"}))


def test_record_then_replay_reproduces_a_run_exactly_without_a_server(tmp_path, llm_operator):
    cassette = tmp_path / "run.jsonl"
    rc = RUNS[1].model_copy(update={"operator": "llm"})
    srv = FakeChatServer(flaky_model(every=3))
    with srv as url:
        rec_cfg = cfg_for(url, mode="record", cassette=cassette)
        llm_operator(rec_cfg)
        recorded = run(rc, verifier=LLMVerifier(rec_cfg))
    assert recorded.trace["llm"]["llm_invalid_answers"] >= 1
    n_lines = len(cassette.read_text().splitlines())
    assert n_lines == len(srv.requests)

    play_cfg = cfg_for(url, mode="replay", cassette=cassette)  # the server is stopped
    llm_operator(play_cfg)
    replayed = run(rc, verifier=LLMVerifier(play_cfg))
    assert replayed.trace == recorded.trace
    assert replayed.metrics == recorded.metrics
    assert len(cassette.read_text().splitlines()) == n_lines  # replay never writes
