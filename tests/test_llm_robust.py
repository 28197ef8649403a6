"""The LLM path under hostile servers (issue 13): protocol errors fall back, answers and
feedback are capped, and the trace tells every attempt and every fallback."""

from __future__ import annotations

import json

import pytest

from vah.cli import main
from vah.llm import LLMConfig, LLMProtocolError
from vah.llm.base import ChatRequest
from vah.llm.fake_server import FakeChatServer, Reply
from vah.llm.jsonx import extract_json
from vah.llm.live import LiveBackend

RUN = [
    "run",
    "-m",
    "vah",
    "-c",
    "low",
    "-n",
    "4",
    "-s",
    "1",
    "--verifier",
    "llm",
    "--llm-model",
    "fake",
    "--llm-max-retries",
    "0",
]


@pytest.mark.parametrize(
    "raw",
    [
        '{"choices": "nope"}',
        '{"choices": [1]}',
        '{"choices": [{"message": {"content": 5}}]}',
        '{"choices": [{"message": "x"}]}',
        '{"choices": []}',
        "[]",
        "null",
        '{"choices": [{"finish_reason": 3}]}',
    ],
)
def test_a_200_that_is_not_a_chat_completion_is_a_protocol_error(raw):
    with FakeChatServer(default=Reply(raw=raw)) as url:
        b = LiveBackend(LLMConfig(base_url=url, max_retries=0))
        with pytest.raises(LLMProtocolError):
            b.complete(ChatRequest(({"role": "user", "content": "hi"},)))
    assert [e.error_type for e in b.exchanges] == ["LLMProtocolError"]


def _verifier_calls(tmp_path, capsys, server: FakeChatServer, *extra: str) -> list[dict]:
    tr = tmp_path / "t.json"
    with server as url:
        assert main([*RUN, "--llm-base-url", url, "--trace", str(tr), "--json", *extra]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["metrics"]["llm_fallbacks"] >= 1
    calls = json.loads(tr.read_text())["verifier_calls"]
    assert calls
    return calls


def test_protocol_errors_fall_back_and_the_trace_says_so(tmp_path, capsys):
    calls = _verifier_calls(
        tmp_path, capsys, FakeChatServer(default=Reply(raw='{"choices": "nope"}'))
    )
    for c in calls:
        assert (
            c["module"] == "llm" and c["fallback"] is True and c["answered_by"] == "deterministic"
        )
        assert c["llm_attempts"][0]["error_type"] == "LLMProtocolError"
        assert "not a chat completion" in c["fallback_why"]


def test_rejected_answers_are_recorded_and_the_fallback_flagged(tmp_path, capsys):
    calls = _verifier_calls(tmp_path, capsys, FakeChatServer(default=Reply.ok("robot 0 should go")))
    c = calls[0]
    assert c["fallback"] is True and len(c["llm_attempts"]) == 3
    assert all(
        a["answer"] == "robot 0 should go" and a["valid"] is False and a["problems"]
        for a in c["llm_attempts"]
    )


def test_huge_answers_are_not_parsed_nor_echoed_whole(tmp_path, capsys):
    srv = FakeChatServer(default=Reply.ok("[" * 1_000 + "x" * 2_000_000))
    calls = _verifier_calls(tmp_path, capsys, srv)
    cfg = LLMConfig()
    biggest = max(len(json.dumps(b)) for b in srv.requests)
    first = len(json.dumps(srv.requests[0]))
    # a repair request carries at most the cut answer and the cut problems beyond the first request
    assert biggest <= first + 2 * cfg.max_feedback_chars + 2_000
    a = calls[0]["llm_attempts"][0]
    assert "over the limit" in a["problems"][0] and len(a["answer"]) < cfg.max_feedback_chars + 100


def test_valid_llm_answers_are_recorded_too(tmp_path, capsys):
    from tests.test_llm_run import perfect_model

    tr = tmp_path / "t.json"
    with FakeChatServer(perfect_model) as url:
        assert main([*RUN, "--llm-base-url", url, "--trace", str(tr)]) == 0
    calls = json.loads(tr.read_text())["verifier_calls"]
    assert all(c["fallback"] is False and c["llm_attempts"][-1]["valid"] for c in calls)


def test_llm_timeout_and_retries_options(tmp_path, capsys):
    srv = FakeChatServer(default=Reply.slow(5.0))
    calls = _verifier_calls(tmp_path, capsys, srv, "--llm-timeout", "0.2")
    assert calls[0]["llm_attempts"][0]["error_type"] == "LLMTimeout"
    assert len(srv.requests) == len(calls)  # --llm-max-retries 0: one request per call
    for bad in ("0", "-1", "nan", "inf", "100000"):
        assert main([*RUN, "--llm-base-url", "http://127.0.0.1:9/v1", "--llm-timeout", bad]) == 2
    assert capsys.readouterr().err.count("timeout") == 5


@pytest.mark.parametrize(
    "content",
    [
        "[" * 100_000,
        '{"a": ' + "9" * 5000 + "}",
        "[" * 70 + "]" * 70,
        "```json\n" + "[" * 5000 + "\n```",
    ],
)
def test_hostile_json_answers_are_parse_problems(content):
    got = extract_json(content)
    assert not got.ok and got.problem


def test_hostile_cassette_lines_are_one_line_errors(tmp_path, capsys):
    cas = tmp_path / "c.jsonl"
    for line in (
        '{"key": 1}',
        "[1]",
        '{"key": "k", "attempt": 1, "exchange": {"model": "m", "prompt_hash": "k", "content": 5}}',
        "NaN",
        "\xff",
    ):
        cas.write_text(line + "\n")
        assert main([*RUN, "--llm-mode", "replay", "--llm-cassette", str(cas)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "c.jsonl" in err
    assert (
        main(
            [
                *RUN,
                "--llm-mode",
                "record",
                "--llm-cassette",
                "/dev/null",
                "--llm-base-url",
                "http://x/v1",
            ]
        )
        == 2
    )
    assert "character device" in capsys.readouterr().err


@pytest.mark.parametrize(
    "url", ["http://[::1", "notaurl", "ftp://x/v1", "http://127.0.0.1:99999/v1", "http://"]
)
def test_bad_endpoint_urls_are_one_line_errors(capsys, url):
    assert main([*RUN, "--llm-base-url", url]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "base_url" in err
