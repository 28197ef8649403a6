"""`LLMConfig`: every setting of one OpenAI-compatible chat-completions endpoint.

The config is frozen (a run's LLM settings never change under it) and fully
declarative, so a sweep can ship it to worker processes. ``from_env`` fills the
endpoint from ``VAH_LLM_BASE_URL`` and ``VAH_LLM_MODEL`` and lets explicit
(CLI) values override them; a bad value becomes a one-line `ConfigError`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal
from urllib.parse import urlsplit

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from vah.errors import ConfigError

ENV_BASE_URL = "VAH_LLM_BASE_URL"
ENV_MODEL = "VAH_LLM_MODEL"

Mode = Literal["live", "record", "replay"]
OnInvalid = Literal["fallback", "fail"]
ReasoningEffort = Literal["minimal", "low", "medium", "high"]


class LLMConfig(BaseModel):
    """How to reach the model and how to treat its answers."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    base_url: str | None = Field(
        None,
        description="Base URL of the OpenAI-compatible API, including the version path "
        "(e.g. http://127.0.0.1:8000/v1). Required in live and record modes.",
    )
    model: str = Field(
        "gpt-oss-120b",
        description="Model name sent in every request (the paper used gpt-oss-120b).",
    )
    api_key_env: str = Field(
        "OPENAI_API_KEY",
        description="Name of the environment variable holding the API key (the key itself is never "
        "stored in the config). Unset means a placeholder key, which local servers accept.",
    )
    timeout: float = Field(
        120.0,
        gt=0,
        le=3600,
        allow_inf_nan=False,
        description="Seconds to wait for one HTTP response before the client gives up.",
    )
    max_retries: int = Field(
        2,
        ge=0,
        le=10,
        description="Transport retries done by the openai client (HTTP 408/409/429/5xx, "
        "connection errors, timeouts). The repair loop never retries transport "
        "failures itself.",
    )
    temperature: float = Field(
        0.0, ge=0.0, le=2.0, description="Sampling temperature; 0 for reproducible answers."
    )
    seed: int | None = Field(0, description="Sampling seed sent to the server (None: not sent).")
    reasoning_effort: ReasoningEffort | None = Field(
        None,
        description="Reasoning effort for reasoning models such as gpt-oss (None: server default, "
        "not sent).",
    )
    max_tokens: int | None = Field(
        8192,
        gt=0,
        description="Upper bound on generated tokens, reasoning included on most servers (None: "
        "not sent). Too small a value shows up as a 'length' finish.",
    )
    max_attempts: int = Field(
        3,
        ge=1,
        le=20,
        description="Answers asked per decision: the first one plus repairs after a parse error "
        "or a rule violation.",
    )
    max_answer_chars: int = Field(
        100_000,
        ge=1,
        le=100_000_000,
        description="Longest answer content accepted: a longer one is an invalid answer, rejected "
        "unparsed (a 12 MB answer must not be parsed, echoed or stored).",
    )
    max_feedback_chars: int = Field(
        16_000,
        ge=200,
        le=10_000_000,
        description="Longest rejected answer echoed back in a repair message, and longest list of "
        "its problems sent with it; also the cut of each raw answer recorded in the "
        "trace.",
    )
    on_invalid: OnInvalid = Field(
        "fallback",
        description="After max_attempts invalid answers (or a transport failure): 'fallback' to "
        "the deterministic implementation for that call, or 'fail' with an error.",
    )
    mode: Mode = Field(
        "live",
        description="'live' talks to the server; 'record' also appends every exchange to the "
        "cassette; 'replay' answers from the cassette only and never opens a "
        "connection.",
    )
    cassette: Path | None = Field(
        None, description="JSONL cassette file; required in record and replay modes."
    )

    @field_validator("base_url")
    @classmethod
    def _url(cls, v: str | None) -> str | None:
        if v is None:
            return v
        try:
            parts = urlsplit(v)
            parts.port  # noqa: B018  # raises on a bad port
        except ValueError as err:
            raise ValueError(f"not a URL ({err})") from None
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise ValueError(
                "expected an http:// or https:// URL with a host, e.g. http://127.0.0.1:8000/v1"
            )
        return v

    @model_validator(mode="after")
    def _cassette_for_mode(self) -> LLMConfig:
        if self.mode in ("record", "replay") and self.cassette is None:
            raise ValueError(f"mode {self.mode!r} needs a cassette file")
        return self

    @classmethod
    def build(cls, **fields: Any) -> LLMConfig:
        """Like the constructor, but a bad field is a one-line `ConfigError`."""
        try:
            return cls(**fields)
        except ValidationError as err:
            problems = "; ".join(
                f"{'.'.join(str(p) for p in e['loc']) or 'config'}: {e['msg']}"
                for e in err.errors()
            )
            raise ConfigError(f"invalid LLM configuration: {problems}") from None

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None, **overrides: Any) -> LLMConfig:
        """Read ``VAH_LLM_BASE_URL`` / ``VAH_LLM_MODEL``; non-None ``overrides`` win.

        Overrides of ``None`` are ignored so a CLI can pass its options through unchanged.
        """
        if env is None:
            env = os.environ
        fields: dict[str, Any] = {}
        if env.get(ENV_BASE_URL):
            fields["base_url"] = env[ENV_BASE_URL]
        if env.get(ENV_MODEL):
            fields["model"] = env[ENV_MODEL]
        fields.update({k: v for k, v in overrides.items() if v is not None})
        return cls.build(**fields)

    def api_key(self) -> str:
        """The API key from ``api_key_env``, or a placeholder (local servers ignore it)."""
        return os.environ.get(self.api_key_env) or "EMPTY"


def require_endpoint(cfg: LLMConfig | None, what: str) -> LLMConfig:
    """``cfg``, or a `ConfigError` saying how to give the ``what`` 'llm' an endpoint."""
    if cfg is None:
        raise ConfigError(
            f"{what} 'llm' needs an endpoint: --llm-base-url and --llm-model (or {ENV_BASE_URL}, "
            f"{ENV_MODEL})"
        )
    return cfg
