"""The live backend: the official ``openai`` client against any OpenAI-compatible server.

Non-streaming chat completions only. Transport retries (HTTP 408/409/429/5xx,
connection errors, timeouts) are the client's (``max_retries``); whatever still
fails becomes a typed `LLMTransportError` carrying the failed `Exchange`.
"""

from __future__ import annotations

import time
from typing import Any

from vah.errors import ConfigError, one_line
from vah.llm.base import ChatRequest, Exchange, log_exchange, prompt_hash, request_body
from vah.llm.config import LLMConfig
from vah.llm.errors import (
    LLMConnectionError,
    LLMError,
    LLMHTTPError,
    LLMProtocolError,
    LLMTimeout,
    LLMTransportError,
)


def _openai():
    """The ``openai`` package, imported on first use: importing it costs about as much CPU
    as the rest of ``vah`` together (1.5 s here), and only LLM runs need it."""
    import openai

    return openai


def _reasoning_of(message: Any) -> str:
    """Reasoning text: vLLM and Ollama name it ``reasoning_content`` or ``reasoning``; read both."""
    parts = []
    for name in ("reasoning_content", "reasoning"):
        value = getattr(message, name, None)
        if value is None and getattr(message, "model_extra", None):
            value = message.model_extra.get(name)
        if isinstance(value, str) and value and value not in parts:
            parts.append(value)
    return "\n".join(parts)


def _kind(v: Any) -> str:
    return "missing" if v is None else f"a {type(v).__name__}"


def _clip(err: Exception, limit: int = 300) -> str:
    """An error's text on one short line: a server's error body can be megabytes."""
    return one_line(f"{type(err).__name__}: {err}", limit)


def _map_error(err: Exception, cfg: LLMConfig) -> LLMError:
    """Turn an ``openai`` exception into the `vah` error tree with a useful one-line message."""
    openai = _openai()
    where = f"{cfg.base_url} (model {cfg.model!r})"
    if isinstance(err, openai.APITimeoutError):
        return LLMTimeout(
            f"no answer from {where} within {cfg.timeout:g}s after {cfg.max_retries} retries"
        )
    if isinstance(err, openai.APIConnectionError):
        return LLMConnectionError(f"cannot reach {where}: {one_line(str(err), 300)}")
    if isinstance(err, openai.AuthenticationError):
        return LLMHTTPError(
            f"{where} rejected the API key from ${cfg.api_key_env}: {one_line(str(err), 300)}",
            err.status_code,
        )
    if isinstance(err, openai.APIStatusError):
        return LLMHTTPError(
            f"{where} answered HTTP {err.status_code}: {one_line(str(err.message), 300)}",
            err.status_code,
        )
    return LLMTransportError(f"chat completion from {where} failed: {_clip(err)}")


class LiveBackend:
    """Sends each request to ``cfg.base_url`` with the settings of ``cfg``."""

    def __init__(self, cfg: LLMConfig) -> None:
        if not cfg.base_url:
            raise ConfigError(
                "the LLM needs a base URL: pass --llm-base-url or set VAH_LLM_BASE_URL"
            )
        self.cfg = cfg
        openai = _openai()
        try:
            self.client = openai.OpenAI(
                base_url=cfg.base_url,
                api_key=cfg.api_key(),
                timeout=cfg.timeout,
                max_retries=cfg.max_retries,
            )
        except (
            Exception
        ) as err:  # the client parses the URL here (httpx's InvalidURL is no ValueError)
            raise ConfigError(
                f"--llm-base-url {one_line(cfg.base_url, 120)!r}: not a usable URL "
                f"({_clip(err, 160)})"
            ) from None
        self.exchanges: list[Exchange] = []

    def complete(self, request: ChatRequest) -> Exchange:
        """One non-streaming chat completion; raises `LLMTransportError` (with ``.exchange``) on
        failure."""
        body = request_body(self.cfg, request)
        key = prompt_hash(body)
        start = time.perf_counter()
        try:
            resp = self.client.chat.completions.create(**body)
        except _openai().OpenAIError as err:
            raise self._failed(_map_error(err, self.cfg), key, request, start) from err
        except ValueError as err:  # a 200 whose body is not JSON, or not a chat completion
            raise self._failed(
                LLMProtocolError(
                    f"{self.cfg.base_url} sent a malformed chat completion: {_clip(err)}"
                ),
                key,
                request,
                start,
            ) from err
        latency = time.perf_counter() - start
        try:
            ex = self._exchange(resp, key, request, latency)
        except (AttributeError, TypeError, IndexError, KeyError, ValueError) as err:
            # the client builds its response objects without validation: `{"choices": "nope"}`
            # arrives as is
            raise self._failed(
                LLMProtocolError(
                    f"{self.cfg.base_url} sent a 200 that is not a chat completion ({_clip(err)})"
                ),
                key,
                request,
                start,
            ) from None
        self._keep(ex)
        return ex

    def _exchange(self, resp: Any, key: str, request: ChatRequest, latency: float) -> Exchange:
        """The `Exchange` of a response, every field type-checked (`ValueError` when it is not a
        chat completion)."""
        choices = getattr(resp, "choices", None)
        if not isinstance(choices, list) or not choices:
            raise ValueError(f"'choices' is {_kind(choices)}, not a non-empty list")
        choice = choices[0]
        message = getattr(choice, "message", None)
        if message is None or isinstance(message, str | int | float | list | dict):
            raise ValueError(f"'choices[0].message' is {_kind(message)}, not a message object")
        content = getattr(message, "content", None)
        if content is not None and not isinstance(content, str):
            raise ValueError(f"'choices[0].message.content' is {_kind(content)}, not a string")
        finish = getattr(choice, "finish_reason", None)
        if finish is not None and not isinstance(finish, str):
            raise ValueError(f"'choices[0].finish_reason' is {_kind(finish)}, not a string")
        model = getattr(resp, "model", None)
        usage = getattr(resp, "usage", None)

        def tokens(name: str) -> int:
            v = getattr(usage, name, None) if usage is not None else None
            return v if isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 10**12 else 0

        prompt, completion = tokens("prompt_tokens"), tokens("completion_tokens")
        return Exchange(
            model=model if isinstance(model, str) and model else self.cfg.model,
            prompt_hash=key,
            attempt=request.attempt,
            content=content or "",
            reasoning=_reasoning_of(message),
            finish_reason=finish,
            latency_s=latency,
            prompt_tokens=prompt,
            completion_tokens=completion,
            total_tokens=tokens("total_tokens") or prompt + completion,
            purpose=request.purpose,
        )

    def _failed(self, err: LLMError, key: str, request: ChatRequest, start: float) -> LLMError:
        """Log the failed exchange and attach it to ``err`` (the record backend stores it)."""
        ex = Exchange(
            model=self.cfg.model,
            prompt_hash=key,
            attempt=request.attempt,
            latency_s=time.perf_counter() - start,
            error=str(err),
            error_type=type(err).__name__,
            purpose=request.purpose,
        )
        self._keep(ex)
        err.exchange = ex  # type: ignore[attr-defined]
        return err

    def _keep(self, ex: Exchange) -> None:
        self.exchanges.append(ex)
        log_exchange(ex)

    def close(self) -> None:
        self.client.close()
