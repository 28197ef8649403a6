"""The one-method chat-completions interface and the records it produces.

A backend turns a `ChatRequest` (messages, optional response format, attempt
number) into an `Exchange`, the logged record of one request and its answer.
Sampling settings (model, temperature, seed, ...) belong to the backend's
`LLMConfig`, so ``request_body`` is the exact JSON sent and ``prompt_hash`` a
stable key of it: that is what cassettes are keyed by.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol, runtime_checkable

from vah.llm.config import LLMConfig

log = logging.getLogger("vah.llm")

Message = dict[str, str]


@dataclass(frozen=True)
class ChatRequest:
    """What a caller asks: the conversation, an optional ``response_format`` and the attempt number.

    ``attempt`` (1-based) is the repair-loop attempt; it is part of the cassette key so
    two identical requests at different attempts are recorded separately. ``purpose``
    only labels logs (e.g. 'verifier', 'operator').
    """

    messages: tuple[Message, ...]
    response_format: dict[str, Any] | None = None
    attempt: int = 1
    purpose: str = ""


@dataclass(frozen=True)
class Exchange:
    """The log record of one chat-completions exchange (also one cassette line)."""

    model: str
    prompt_hash: str
    attempt: int = 1
    content: str = ""
    reasoning: str = ""
    finish_reason: str | None = None
    latency_s: float = 0.0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    total_tokens: int = 0
    error: str | None = None  # a transport failure, replayed as the same failure
    error_type: str | None = None
    purpose: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Every field, JSON-ready (a cassette line's ``exchange``)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Exchange:
        """The inverse of `to_dict`; unknown keys (from newer cassettes) are ignored."""
        known = {k: data[k] for k in cls.__dataclass_fields__ if k in data}
        return cls(**known)

    def summary(self) -> dict[str, Any]:
        """A compact form for traces (no raw reasoning, which can be long)."""
        return {
            "model": self.model,
            "prompt_hash": self.prompt_hash,
            "attempt": self.attempt,
            "finish_reason": self.finish_reason,
            "latency_s": round(self.latency_s, 4),
            "prompt_tokens": self.prompt_tokens,
            "completion_tokens": self.completion_tokens,
            **({"error": self.error} if self.error else {}),
        }


@runtime_checkable
class ChatBackend(Protocol):
    """Anything that answers chat-completions requests."""

    def complete(self, request: ChatRequest) -> Exchange:
        """Send one request and return its exchange; transport failures raise `LLMError`."""
        ...


def request_body(cfg: LLMConfig, request: ChatRequest) -> dict[str, Any]:
    """The JSON body of the request, with unset optional settings left out (some servers reject
    them)."""
    body: dict[str, Any] = {
        "model": cfg.model,
        "messages": [dict(m) for m in request.messages],
        "temperature": cfg.temperature,
        "stream": False,
    }
    if cfg.seed is not None:
        body["seed"] = cfg.seed
    if cfg.max_tokens is not None:
        body["max_tokens"] = cfg.max_tokens
    if cfg.reasoning_effort is not None:
        body["reasoning_effort"] = cfg.reasoning_effort
    if request.response_format is not None:
        body["response_format"] = request.response_format
    return body


def canonical_json(value: Any) -> str:
    """Key-sorted, compact, ASCII JSON: the same value always gives the same text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def prompt_hash(body: dict[str, Any]) -> str:
    """sha256 of the canonical request body (the attempt number is keyed separately)."""
    return hashlib.sha256(canonical_json(body).encode("utf-8")).hexdigest()


def log_exchange(ex: Exchange) -> None:
    """Emit one exchange on the ``vah.llm`` logger (DEBUG carries the raw content)."""
    if ex.error:
        log.warning(
            "llm %s attempt %d %s failed after %.3fs: %s",
            ex.purpose or "call",
            ex.attempt,
            ex.prompt_hash[:12],
            ex.latency_s,
            ex.error,
        )
    else:
        log.info(
            "llm %s attempt %d %s model=%s finish=%s tokens=%d+%d latency=%.3fs",
            ex.purpose or "call",
            ex.attempt,
            ex.prompt_hash[:12],
            ex.model,
            ex.finish_reason,
            ex.prompt_tokens,
            ex.completion_tokens,
            ex.latency_s,
        )
    log.debug("llm content %s: %r reasoning: %r", ex.prompt_hash[:12], ex.content, ex.reasoning)
