"""The live backend: the official ``openai`` client against any OpenAI-compatible server.

Non-streaming chat completions only. Transport retries (HTTP 408/409/429/5xx,
connection errors, timeouts) are the client's (``max_retries``); whatever still
fails becomes a typed `LLMTransportError` carrying the failed `Exchange`.
"""

from __future__ import annotations

import time
from typing import Any

import openai

from vah.errors import ConfigError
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


def _map_error(err: Exception, cfg: LLMConfig) -> LLMError:
    """Turn an ``openai`` exception into the `vah` error tree with a useful one-line message."""
    where = f"{cfg.base_url} (model {cfg.model!r})"
    if isinstance(err, openai.APITimeoutError):
        return LLMTimeout(f"no answer from {where} within {cfg.timeout:g}s after {cfg.max_retries} retries")
    if isinstance(err, openai.APIConnectionError):
        return LLMConnectionError(f"cannot reach {where}: {err}")
    if isinstance(err, openai.AuthenticationError):
        return LLMHTTPError(f"{where} rejected the API key from ${cfg.api_key_env}: {err}", err.status_code)
    if isinstance(err, openai.APIStatusError):
        return LLMHTTPError(f"{where} answered HTTP {err.status_code}: {err.message}", err.status_code)
    return LLMTransportError(f"chat completion from {where} failed: {type(err).__name__}: {err}")


class LiveBackend:
    """Sends each request to ``cfg.base_url`` with the settings of ``cfg``."""

    def __init__(self, cfg: LLMConfig) -> None:
        if not cfg.base_url:
            raise ConfigError("the LLM needs a base URL: pass --llm-base-url or set VAH_LLM_BASE_URL")
        self.cfg = cfg
        self.client = openai.OpenAI(
            base_url=cfg.base_url, api_key=cfg.api_key(), timeout=cfg.timeout, max_retries=cfg.max_retries
        )
        self.exchanges: list[Exchange] = []

    def complete(self, request: ChatRequest) -> Exchange:
        """One non-streaming chat completion; raises `LLMTransportError` (with ``.exchange``) on failure."""
        body = request_body(self.cfg, request)
        key = prompt_hash(body)
        start = time.perf_counter()
        try:
            resp = self.client.chat.completions.create(**body)
        except openai.OpenAIError as err:
            raise self._failed(_map_error(err, self.cfg), key, request, start) from err
        except ValueError as err:  # a 200 whose body is not JSON, or not a chat completion
            raise self._failed(LLMProtocolError(
                f"{self.cfg.base_url} sent a malformed chat completion: {type(err).__name__}: {err}"),
                key, request, start) from err
        latency = time.perf_counter() - start
        choices = getattr(resp, "choices", None)
        if not choices:
            raise self._failed(LLMProtocolError(f"{self.cfg.base_url} sent a chat completion without choices"),
                               key, request, start)
        choice = choices[0]
        message = choice.message
        usage = resp.usage
        ex = Exchange(
            model=resp.model or self.cfg.model,
            prompt_hash=key,
            attempt=request.attempt,
            content=(message.content or "") if message is not None else "",
            reasoning=_reasoning_of(message) if message is not None else "",
            finish_reason=choice.finish_reason,
            latency_s=latency,
            prompt_tokens=(usage.prompt_tokens or 0) if usage else 0,
            completion_tokens=(usage.completion_tokens or 0) if usage else 0,
            total_tokens=((usage.total_tokens or 0) or (usage.prompt_tokens or 0) + (usage.completion_tokens or 0))
            if usage else 0,
            purpose=request.purpose,
        )
        self._keep(ex)
        return ex

    def _failed(self, err: LLMError, key: str, request: ChatRequest, start: float) -> LLMError:
        """Log the failed exchange and attach it to ``err`` (the record backend stores it)."""
        ex = Exchange(model=self.cfg.model, prompt_hash=key, attempt=request.attempt,
                      latency_s=time.perf_counter() - start, error=str(err), error_type=type(err).__name__,
                      purpose=request.purpose)
        self._keep(ex)
        err.exchange = ex  # type: ignore[attr-defined]
        return err

    def _keep(self, ex: Exchange) -> None:
        self.exchanges.append(ex)
        log_exchange(ex)

    def close(self) -> None:
        self.client.close()
