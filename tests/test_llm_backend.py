"""The chat-completions backends against the fake OpenAI-compatible server on 127.0.0.1."""

from __future__ import annotations

import json
import time

import pytest

from vah.errors import CassetteMiss, ConfigError, LLMError
from vah.llm import (
    ChatRequest,
    EmptyAnswer,
    Exchange,
    LiveBackend,
    LLMConfig,
    LLMHTTPError,
    LLMTimeout,
    ReplayBackend,
    ScriptedBackend,
    TruncatedAnswer,
    extract_json,
    make_backend,
    prompt_hash,
    read_cassette,
    request_body,
)
from vah.llm.fake_server import FakeChatServer, Reply


def req(text: str = "hello", attempt: int = 1, fmt: dict | None = None) -> ChatRequest:
    return ChatRequest(
        ({"role": "system", "content": "be brief"}, {"role": "user", "content": text}), fmt, attempt
    )


def cfg_for(url: str | None, **kw) -> LLMConfig:
    # short timeout and one client retry keep every test well under a second or two
    base = {"base_url": url, "model": "fake-model", "timeout": 0.4, "max_retries": 1}
    return LLMConfig(**{**base, **kw})


def test_valid_exchange_is_logged_and_the_body_is_exact(monkeypatch):
    monkeypatch.setenv("VAH_TEST_KEY", "sekrit")
    srv = FakeChatServer([Reply.ok('{"ok": true}', reasoning="because", usage=(11, 3))])
    with srv as url:
        cfg = cfg_for(
            url, api_key_env="VAH_TEST_KEY", seed=7, reasoning_effort="low", max_tokens=256
        )
        backend = make_backend(cfg)
        assert isinstance(backend, LiveBackend)
        fmt = {"type": "json_object"}
        ex = backend.complete(req(fmt=fmt))
    body = srv.requests[0]
    assert body == request_body(cfg, req(fmt=fmt))
    assert body["seed"] == 7 and body["reasoning_effort"] == "low" and body["max_tokens"] == 256
    assert body["stream"] is False and body["temperature"] == 0.0 and body["response_format"] == fmt
    assert srv.headers[0]["authorization"] == "Bearer sekrit"
    assert ex.content == '{"ok": true}' and ex.reasoning == "because" and ex.finish_reason == "stop"
    assert (ex.prompt_tokens, ex.completion_tokens, ex.total_tokens) == (11, 3, 14)
    assert ex.prompt_hash == prompt_hash(body) and ex.model == "fake-model" and ex.latency_s > 0
    assert backend.exchanges == [ex]
    assert extract_json(ex.content, ex.finish_reason).value == {"ok": True}


def test_reasoning_is_read_from_both_field_names():
    srv = FakeChatServer(
        [
            Reply.ok("{}", reasoning="r1", reasoning_field="reasoning"),
            Reply.ok("{}", reasoning="r2", reasoning_field="reasoning_content"),
        ]
    )
    with srv as url:
        b = LiveBackend(cfg_for(url))
        assert [b.complete(req()).reasoning, b.complete(req()).reasoning] == ["r1", "r2"]


def test_models_endpoint():
    with FakeChatServer(model="m1") as url:
        b = LiveBackend(cfg_for(url))
        assert [m.id for m in b.client.models.list()] == ["m1"]


def test_http_500_is_retried_by_the_client_then_succeeds():
    srv = FakeChatServer([Reply.error(500), Reply.ok("{}")])
    with srv as url:
        ex = LiveBackend(cfg_for(url)).complete(req())
    assert ex.content == "{}" and len(srv.requests) == 2


def test_http_500_after_retries_is_an_llm_error():
    srv = FakeChatServer([Reply.error(500), Reply.error(500), Reply.ok("{}")])
    with srv as url:
        b = LiveBackend(cfg_for(url))
        with pytest.raises(LLMHTTPError) as info:
            b.complete(req())
    assert isinstance(info.value, LLMError) and info.value.status == 500
    assert len(srv.requests) == 2  # first try + max_retries=1, never more
    assert b.exchanges[-1].error and b.exchanges[-1].error_type == "LLMHTTPError"


def test_timeout_is_retried_by_the_client_then_raises():
    srv = FakeChatServer([Reply.slow(2.0), Reply.slow(2.0)])
    with srv as url:
        start = time.perf_counter()
        with pytest.raises(LLMTimeout):
            LiveBackend(cfg_for(url, timeout=0.2)).complete(req())
        assert time.perf_counter() - start < 2.0
    assert len(srv.requests) == 2


def test_timeout_then_answer():
    srv = FakeChatServer([Reply.slow(2.0), Reply.ok('{"a": 1}')])
    with srv as url:
        assert LiveBackend(cfg_for(url, timeout=0.2)).complete(req()).content == '{"a": 1}'


def test_empty_content_and_length_finish_are_typed_outcomes():
    srv = FakeChatServer(
        [Reply.empty(reasoning="all my thoughts"), Reply.length('{"roles": [{"rob')]
    )
    with srv as url:
        b = LiveBackend(cfg_for(url))
        empty, cut = b.complete(req()), b.complete(req())
    assert empty.content == "" and empty.reasoning == "all my thoughts"
    out = extract_json(empty.content, empty.finish_reason)
    assert out.kind == "empty"
    with pytest.raises(EmptyAnswer):
        out.unwrap()
    assert cut.finish_reason == "length"
    out = extract_json(cut.content, cut.finish_reason)
    assert out.kind == "truncated" and "length" in out.problem
    with pytest.raises(TruncatedAnswer):
        out.unwrap()


@pytest.mark.parametrize(
    ("content", "kind", "value"),
    [
        ('{"a": [1, 2]}', "ok", {"a": [1, 2]}),
        ('```json\n{"a": 1}\n```', "ok", {"a": 1}),
        ('```\n{"a": 1}\n```', "ok", {"a": 1}),
        ('Sure! Here is the answer:\n{"a": {"b": 2}}\nHope this helps.', "ok", {"a": {"b": 2}}),
        ('<|channel|>final<|message|>{"a": 3}', "ok", {"a": 3}),
        ('first [1] then {"a": 4}', "ok", {"a": 4}),
        ("", "empty", None),
        ("   \n", "empty", None),
        ("I cannot help with that.", "no_json", None),
        ('{"a": 1,, }', "invalid_json", None),
        ("Here: {'a': 1}", "invalid_json", None),
    ],
)
def test_extract_json(content, kind, value):
    out = extract_json(content, "stop")
    assert out.kind == kind
    if kind == "ok":
        assert out.value == value
    else:
        assert out.problem


def test_length_finish_wins_even_if_the_text_parses():
    assert extract_json('{"a": 1}', "length").kind == "truncated"


def test_record_then_replay_reproduces_every_exchange_without_a_server(tmp_path):
    cassette = tmp_path / "llm.jsonl"
    srv = FakeChatServer(
        [
            Reply.ok('{"n": 1}', reasoning="r"),
            Reply.error(500),
            Reply.error(500),
            Reply.ok('{"n": 2}'),
            Reply.ok('{"n": 3}'),
        ]
    )
    requests = [req("one"), req("two"), req("one", attempt=2), req("one")]
    recorded: list[Exchange | str] = []
    with srv as url:
        rec_cfg = cfg_for(url, mode="record", cassette=cassette)
        rec = make_backend(rec_cfg)
        for r in requests:
            try:
                recorded.append(rec.complete(r))
            except LLMHTTPError as err:
                recorded.append(f"error: {err}")
    lines = read_cassette(cassette)
    assert len(lines) == 4 and lines[1]["exchange"]["error"]
    assert [entry["attempt"] for entry in lines] == [1, 1, 2, 1]
    assert lines[0]["request"] == srv.requests[0]

    # the server is gone: any live call would be a connection error, not a replay
    play = make_backend(cfg_for(url, mode="replay", cassette=cassette))
    assert isinstance(play, ReplayBackend)
    replayed: list[Exchange | str] = []
    for r in requests:
        try:
            replayed.append(play.complete(r))
        except LLMHTTPError as err:
            replayed.append(f"error: {err}")
    assert replayed == recorded
    assert [e.content for e in replayed if isinstance(e, Exchange)] == [
        '{"n": 1}',
        '{"n": 2}',
        '{"n": 3}',
    ]
    with pytest.raises(CassetteMiss):
        play.complete(req("never asked"))
    with pytest.raises(CassetteMiss):
        play.complete(req("two", attempt=3))  # the attempt number is part of the key
    with pytest.raises(CassetteMiss):  # a different model is a different request
        ReplayBackend(cfg_for(None, model="other", mode="replay", cassette=cassette)).complete(
            req("one")
        )


def test_replay_needs_an_existing_cassette(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        make_backend(LLMConfig(mode="replay", cassette=tmp_path / "missing.jsonl"))
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"key": "x"}\n')
    with pytest.raises(ConfigError, match="bad.jsonl:1"):
        make_backend(LLMConfig(mode="replay", cassette=bad))


def test_config_from_env_and_errors(monkeypatch):
    monkeypatch.setenv("VAH_LLM_BASE_URL", "http://127.0.0.1:9/v1")
    monkeypatch.setenv("VAH_LLM_MODEL", "gpt-oss-20b")
    cfg = LLMConfig.from_env()
    assert (cfg.base_url, cfg.model, cfg.max_attempts, cfg.on_invalid, cfg.mode) == (
        "http://127.0.0.1:9/v1",
        "gpt-oss-20b",
        3,
        "fallback",
        "live",
    )
    assert LLMConfig.from_env(model="x", base_url=None).model == "x"  # None overrides are ignored
    assert LLMConfig.from_env(env={}).base_url is None
    with pytest.raises(ConfigError, match="cassette"):
        LLMConfig.from_env(mode="record")
    with pytest.raises(ConfigError, match="timeout"):
        LLMConfig.from_env(timeout=-1)
    with pytest.raises(ConfigError, match="base URL"):
        make_backend(LLMConfig.from_env(env={}))
    with pytest.raises(Exception):  # noqa: B017  # frozen
        cfg.model = "y"  # type: ignore[misc]
    assert json.loads(cfg.model_dump_json())["api_key_env"] == "OPENAI_API_KEY"


def test_scripted_backend_list_function_and_errors():
    b = ScriptedBackend(
        ['{"a": 1}', {"content": "x", "finish_reason": "length"}, LLMTimeout("slow")]
    )
    assert b.complete(req()).content == '{"a": 1}'
    assert b.complete(req()).finish_reason == "length"
    with pytest.raises(LLMTimeout):
        b.complete(req())
    with pytest.raises(LLMError, match="no answer left"):
        b.complete(req())
    f = ScriptedBackend(
        lambda r: json.dumps({"echo": r.messages[-1]["content"], "attempt": r.attempt})
    )
    assert json.loads(f.complete(req("hi", attempt=2)).content) == {"echo": "hi", "attempt": 2}
    assert len(f.requests) == 1


@pytest.mark.parametrize(
    ("content", "kind", "value"),
    [
        ('{"assignments": [{"robot": 0, "role": "Hold"},', "invalid_json", None),
        ('Answer: {"a": [{"b": 1}, ', "invalid_json", None),
        ('{not json} but then {"a": 5}', "ok", {"a": 5}),
        ('{"s": "a } brace", "bad": } then {"a": 6}', "ok", {"a": 6}),
    ],
)
def test_extract_json_never_returns_the_inside_of_a_broken_value(content, kind, value):
    out = extract_json(content)
    assert out.kind == kind and out.value == value


def test_malformed_200_answers_are_protocol_errors():
    from vah.llm import LLMProtocolError

    srv = FakeChatServer(
        [Reply(raw="<html>gateway</html>"), Reply(raw='{"object": "chat.completion"}')]
    )
    with srv as url:
        b = LiveBackend(cfg_for(url, max_retries=0))
        for _ in range(2):
            with pytest.raises(LLMProtocolError):
                b.complete(req())
    assert [e.error_type for e in b.exchanges] == ["LLMProtocolError", "LLMProtocolError"]


def test_strict_schema_only_when_openai_would_accept_it():
    from pydantic import BaseModel, ConfigDict

    from vah.llm.repair import json_schema_format

    class Closed(BaseModel):
        model_config = ConfigDict(extra="forbid")
        a: int

    class Optional_(BaseModel):
        a: int = 0

    assert json_schema_format(Closed, "c")["json_schema"]["strict"] is True
    assert json_schema_format(Optional_, "o")["json_schema"]["strict"] is False
