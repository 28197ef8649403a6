"""Record and replay: exchanges as JSONL lines keyed by (request hash, attempt).

``record`` is the live backend plus an append of every exchange, failures
included, so a replay reproduces a run exactly, HTTP errors and timeouts too.
``replay`` never opens a connection: a request that was not recorded raises
`CassetteMiss`. Identical requests recorded several times are served in
recorded order; past the last one the last answer is repeated (the same request
at temperature 0 and a fixed seed gets the same answer).

One line: ``{"key": sha256, "attempt": n, "request": body, "exchange": {...}}``.
"""

from __future__ import annotations

import fcntl
from collections import defaultdict
from pathlib import Path
from typing import Any

from vah.errors import ConfigError
from vah.files import check_target, loads_json, read_text
from vah.llm import errors as llm_errors
from vah.llm.base import (
    ChatRequest,
    Exchange,
    canonical_json,
    log_exchange,
    prompt_hash,
    request_body,
)
from vah.llm.config import LLMConfig
from vah.llm.errors import CassetteMiss, LLMError
from vah.llm.live import LiveBackend


def _append_line(path: Path, record: dict[str, Any]) -> None:
    """Append one line under an exclusive lock (parallel sweep workers may share a cassette)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    line = canonical_json(record) + "\n"
    with path.open("a", encoding="utf-8") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            fh.write(line)
            fh.flush()
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


class RecordBackend:
    """Live exchanges, each appended to ``cfg.cassette``."""

    def __init__(self, cfg: LLMConfig, live: LiveBackend | None = None) -> None:
        if cfg.cassette is None:
            raise ConfigError("record mode needs a cassette file (--llm-cassette)")
        self.cfg = cfg
        self.path = Path(cfg.cassette)
        check_target(self.path)  # appending to a FIFO or device would block or harm
        self.live = live or LiveBackend(cfg)
        self.exchanges: list[Exchange] = []

    def complete(self, request: ChatRequest) -> Exchange:
        body = request_body(self.cfg, request)
        try:
            ex = self.live.complete(request)
        except LLMError as err:
            failed = getattr(err, "exchange", None)
            if failed is not None:
                self._write(body, failed)
            raise
        self._write(body, ex)
        return ex

    def _write(self, body: dict[str, Any], ex: Exchange) -> None:
        self.exchanges.append(ex)
        _append_line(
            self.path,
            {
                "key": ex.prompt_hash,
                "attempt": ex.attempt,
                "request": body,
                "exchange": ex.to_dict(),
            },
        )

    def close(self) -> None:
        self.live.close()


_EXCHANGE_TYPES: dict[str, tuple[type, ...]] = {
    "model": (str,),
    "prompt_hash": (str,),
    "attempt": (int,),
    "content": (str,),
    "reasoning": (str,),
    "finish_reason": (str, type(None)),
    "latency_s": (int, float),
    "prompt_tokens": (int,),
    "completion_tokens": (int,),
    "total_tokens": (int,),
    "error": (str, type(None)),
    "error_type": (str, type(None)),
    "purpose": (str,),
    "extra": (dict,),
}


def _entry_problem(entry: Any) -> str | None:
    """Why ``entry`` is not a cassette line (None when it is one)."""
    if not isinstance(entry, dict):
        return "not a JSON object"
    if not isinstance(entry.get("key"), str):
        return "'key' is not a string"
    att = entry.get("attempt")
    if not isinstance(att, int) or isinstance(att, bool) or not 0 < att < 1000:
        return "'attempt' is not a small positive integer"
    ex = entry.get("exchange")
    if not isinstance(ex, dict):
        return "'exchange' is not an object"
    for k, types in _EXCHANGE_TYPES.items():
        if k in ex and (not isinstance(ex[k], types) or isinstance(ex[k], bool)):
            return f"'exchange.{k}' has the wrong type ({type(ex[k]).__name__})"
    if not isinstance(ex.get("model"), str) or not isinstance(ex.get("prompt_hash"), str):
        return "'exchange' lacks 'model' or 'prompt_hash'"
    return None


def read_cassette(path: Path) -> list[dict[str, Any]]:
    """Every line of a cassette (a bounded read of a regular file); a malformed line is a
    `ConfigError` naming it."""
    entries = []
    text = read_text(path, "cassette", ConfigError, limit_name="cassette_bytes")
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        entry = loads_json(line, f"{path}:{n}", ConfigError)
        why = _entry_problem(entry)
        if why:
            raise ConfigError(f"{path}:{n}: not a cassette line ({why})")
        entries.append(entry)
    return entries


class ReplayBackend:
    """Answers from a cassette only; never a live call."""

    def __init__(self, cfg: LLMConfig) -> None:
        if cfg.cassette is None:
            raise ConfigError("replay mode needs a cassette file (--llm-cassette)")
        self.cfg = cfg
        self.path = Path(cfg.cassette)
        if not self.path.exists():
            raise ConfigError(
                f"cassette {self.path} does not exist (record it first with --llm-mode record)"
            )
        self._index: dict[tuple[str, int], list[dict[str, Any]]] = defaultdict(list)
        for entry in read_cassette(self.path):
            self._index[(entry["key"], int(entry["attempt"]))].append(entry)
        self._served: dict[tuple[str, int], int] = defaultdict(int)
        self.exchanges: list[Exchange] = []

    def complete(self, request: ChatRequest) -> Exchange:
        body = request_body(self.cfg, request)
        key = (prompt_hash(body), request.attempt)
        entries = self._index.get(key)
        if not entries:
            raise CassetteMiss(
                f"cassette {self.path} has no exchange for request {key[0][:12]} attempt {key[1]} "
                f"({request.purpose or 'call'}, model {self.cfg.model!r}); re-record with "
                "--llm-mode record"
            )
        i = min(self._served[key], len(entries) - 1)
        self._served[key] += 1
        ex = Exchange.from_dict(entries[i]["exchange"])
        self.exchanges.append(ex)
        log_exchange(ex)
        if ex.error:
            cls = getattr(llm_errors, ex.error_type or "", None)
            if not (isinstance(cls, type) and issubclass(cls, LLMError)):
                cls = LLMError
            err = cls(ex.error)
            err.exchange = ex  # type: ignore[attr-defined]
            raise err
        return ex

    def close(self) -> None:
        """Nothing to release."""
