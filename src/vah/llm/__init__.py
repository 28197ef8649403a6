"""Chat completions over any OpenAI-compatible endpoint (vLLM, Ollama, llama.cpp, OpenAI).

One interface, `ChatBackend.complete(request) -> Exchange`, and four
implementations: `LiveBackend` (the ``openai`` client), `RecordBackend` (live,
every exchange appended to a JSONL cassette), `ReplayBackend` (cassette only; a
miss raises `CassetteMiss`) and `ScriptedBackend` (tests). ``make_backend(cfg)``
picks one from ``cfg.mode``. `extract_json` reads JSON out of an answer with
typed outcomes. This package sits low in the data flow: it knows nothing of
grids, claims or methods.
"""

from vah.llm.base import (
    ChatBackend,
    ChatRequest,
    Exchange,
    canonical_json,
    prompt_hash,
    request_body,
)
from vah.llm.cassette import RecordBackend, ReplayBackend, read_cassette
from vah.llm.config import ENV_BASE_URL, ENV_MODEL, LLMConfig, require_endpoint
from vah.llm.errors import (
    AnswerError,
    CassetteMiss,
    EmptyAnswer,
    InvalidAnswer,
    InvalidJSON,
    LLMConnectionError,
    LLMError,
    LLMHTTPError,
    LLMProtocolError,
    LLMTimeout,
    LLMTransportError,
    NoJSON,
    TruncatedAnswer,
)
from vah.llm.jsonx import JSONOutcome, extract_json
from vah.llm.live import LiveBackend
from vah.llm.scripted import ScriptedBackend
from vah.llm.stats import LLMStats


def make_backend(cfg: LLMConfig) -> ChatBackend:
    """The backend for ``cfg.mode``: live, record (live + cassette) or replay (cassette only)."""
    if cfg.mode == "replay":
        return ReplayBackend(cfg)
    if cfg.mode == "record":
        return RecordBackend(cfg)
    return LiveBackend(cfg)


__all__ = [
    "ENV_BASE_URL",
    "ENV_MODEL",
    "AnswerError",
    "CassetteMiss",
    "ChatBackend",
    "ChatRequest",
    "EmptyAnswer",
    "Exchange",
    "InvalidAnswer",
    "InvalidJSON",
    "JSONOutcome",
    "LLMConfig",
    "LLMConnectionError",
    "LLMError",
    "LLMHTTPError",
    "LLMProtocolError",
    "LLMStats",
    "LLMTimeout",
    "LLMTransportError",
    "LiveBackend",
    "NoJSON",
    "RecordBackend",
    "ReplayBackend",
    "ScriptedBackend",
    "TruncatedAnswer",
    "canonical_json",
    "extract_json",
    "make_backend",
    "prompt_hash",
    "read_cassette",
    "require_endpoint",
    "request_body",
]
