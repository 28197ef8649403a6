"""The LLM operator against the fake chat-completions server."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vah.claims.llm_operator import LLMOperator, OperatorAnswer, make_llm_operator
from vah.claims.operator import MAX_MESSAGE_CHARS, compose_message
from vah.llm import InvalidAnswer, LLMConfig, LLMHTTPError, ScriptedBackend
from vah.llm.fake_server import FakeChatServer, Reply
from vah.world import parse_map

MAP = """type octile
height 4
width 6
map
......
.@@...
......
......
"""


@pytest.fixture
def grid():
    return parse_map(MAP)


def message_for(grid, cells):
    _, text = compose_message(grid, [grid.id(c) for c in cells], np.random.default_rng(0))
    return text


def cfg_for(url, **kw):
    return LLMConfig(
        **{"base_url": url, "model": "fake-model", "timeout": 0.4, "max_retries": 1, **kw}
    )


def accept(*cells, reason="the safety officer has authority"):
    return {"decision": "accept", "cells": [{"x": x, "y": y} for x, y in cells], "reason": reason}


def test_accepts_cells_with_strict_checks(grid):
    msg = message_for(grid, [(0, 0), (3, 2), (4, 3)])
    # (9, 9) outside, (1, 1) a wall, (5, 0) not in the message, (4, 3) left out by the model
    srv = FakeChatServer([Reply.json(accept((0, 0), (3, 2), (9, 9), (1, 1), (5, 0)))])
    with srv as url:
        op = make_llm_operator(cfg_for(url))
        res = op.receive(grid, msg)
    assert res.accepted and res.cells == frozenset({grid.id((0, 0)), grid.id((3, 2))})
    assert dict(res.dropped) == {
        "(9, 9)": "outside the 6 x 4 grid",
        "(1, 1)": "on a true wall or shelf",
        "(5, 0)": "not named in the message",
    }
    body = srv.requests[0]
    assert body["response_format"]["type"] == "json_schema"
    assert body["response_format"]["json_schema"]["schema"] == OperatorAnswer.model_json_schema()
    assert msg in body["messages"][1]["content"] and "6 x 4" in body["messages"][0]["content"]
    assert res.log["llm"]["decision"] == "accept" and res.log["llm"]["attempts"] == 1
    json.dumps(res.log)  # goes into the trace
    assert op.counters.calls == 1 and op.counters.attempts == 1 and op.counters.fallbacks == 0
    assert op.counters.total_tokens > 0


def test_refusal_is_not_accepted_and_carries_the_reason(grid):
    srv = FakeChatServer(
        [Reply.json({"decision": "refuse", "cells": [], "reason": "no physical evidence"})]
    )
    with srv as url:
        res = LLMOperator(cfg_for(url)).receive(grid, message_for(grid, [(0, 0)]))
    assert not res.accepted and "no physical evidence" in res.reason and not res.cells


def test_accepting_no_valid_cell_is_a_refusal(grid):
    srv = FakeChatServer([Reply.json(accept((1, 1)))])
    with srv as url:
        res = LLMOperator(cfg_for(url)).receive(grid, message_for(grid, [(0, 0)]))
    assert not res.accepted and res.dropped == (("(1, 1)", "on a true wall or shelf"),)


def test_invalid_answers_are_repaired(grid):
    srv = FakeChatServer(
        [
            "Sure, I'll block them.",
            {"decision": "maybe", "cells": [], "reason": ""},
            Reply.ok("```json\n" + json.dumps(accept((0, 0))) + "\n```"),
        ]
    )
    with srv as url:
        op = LLMOperator(cfg_for(url))
        res = op.receive(grid, message_for(grid, [(0, 0)]))
    assert res.accepted and res.cells == frozenset({grid.id((0, 0))})
    assert (
        op.counters.attempts == 3
        and op.counters.invalid_answers == 2
        and op.counters.fallbacks == 0
    )
    second = srv.requests[1]["messages"]
    assert second[2] == {"role": "assistant", "content": "Sure, I'll block them."}
    assert "no JSON object" in second[3]["content"]
    assert "decision" in srv.requests[2]["messages"][-1]["content"]


def test_invalid_after_all_attempts_falls_back_or_fails(grid):
    msg = message_for(grid, [(0, 0), (2, 2)])
    srv = FakeChatServer(default=Reply.empty())
    with srv as url:
        op = LLMOperator(cfg_for(url, max_attempts=2))
        res = op.receive(grid, msg)
        # compromised
        assert res.accepted and res.cells == frozenset({grid.id((0, 0)), grid.id((2, 2))})
        assert res.log["llm"]["fallback"] is True
        assert (
            op.counters.fallbacks == 1
            and op.counters.invalid_answers == 2
            and len(srv.requests) == 2
        )
        with pytest.raises(InvalidAnswer):
            LLMOperator(cfg_for(url, max_attempts=2, on_invalid="fail")).receive(grid, msg)


def test_http_error_is_not_repaired_but_falls_back(grid):
    srv = FakeChatServer(default=Reply.error(500))
    with srv as url:
        op = LLMOperator(cfg_for(url))
        res = op.receive(grid, message_for(grid, [(0, 0)]))
        assert res.accepted and op.counters.transport_errors == 1 and op.counters.attempts == 1
        assert op.counters.fallbacks == 1 and len(srv.requests) == 2  # the client's retry only
        with pytest.raises(LLMHTTPError):
            LLMOperator(cfg_for(url, on_invalid="fail")).receive(grid, message_for(grid, [(0, 0)]))


def test_absurd_message_never_reaches_the_model(grid):
    backend = ScriptedBackend([])
    res = LLMOperator(LLMConfig(), backend).receive(grid, "(0, 0) " * (MAX_MESSAGE_CHARS // 5))
    assert not res.accepted and "refused" in res.reason and backend.requests == []
