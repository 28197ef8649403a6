"""A scripted backend for tests (like httpx's ``MockTransport``): no server, no network.

Each answer is taken from a list, in order, or computed by a function of the
`ChatRequest`. An answer may be a string (the content), a dict of `Exchange`
fields (e.g. ``{"content": "...", "finish_reason": "length"}``), an `Exchange`,
or an exception instance, which is raised as the transport failure.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from vah.llm.base import ChatRequest, Exchange, log_exchange, prompt_hash, request_body
from vah.llm.config import LLMConfig
from vah.llm.errors import LLMError

Answer = str | dict[str, Any] | Exchange | BaseException


class ScriptedBackend:
    """Answers from ``script`` (a list consumed in order, or a function of the request)."""

    def __init__(
        self,
        script: Iterable[Answer] | Callable[[ChatRequest], Answer],
        cfg: LLMConfig | None = None,
    ) -> None:
        self.cfg = cfg or LLMConfig(model="scripted")
        self._fn = script if callable(script) else None
        self._queue: list[Answer] = [] if callable(script) else list(script)
        self.requests: list[ChatRequest] = []
        self.exchanges: list[Exchange] = []

    def push(self, *answers: Answer) -> None:
        """Queue more answers."""
        self._queue.extend(answers)

    def complete(self, request: ChatRequest) -> Exchange:
        self.requests.append(request)
        if self._fn is not None:
            answer = self._fn(request)
        elif self._queue:
            answer = self._queue.pop(0)
        else:
            raise LLMError(f"scripted backend has no answer left for request {len(self.requests)}")
        key = prompt_hash(request_body(self.cfg, request))
        if isinstance(answer, BaseException):
            raise answer
        if isinstance(answer, Exchange):
            ex = answer
        elif isinstance(answer, str):
            ex = Exchange(
                model=self.cfg.model,
                prompt_hash=key,
                attempt=request.attempt,
                content=answer,
                finish_reason="stop",
                purpose=request.purpose,
            )
        else:
            fields = {
                "model": self.cfg.model,
                "prompt_hash": key,
                "attempt": request.attempt,
                "finish_reason": "stop",
                "purpose": request.purpose,
                **answer,
            }
            ex = Exchange.from_dict(fields)
        self.exchanges.append(ex)
        log_exchange(ex)
        return ex

    def close(self) -> None:
        """Nothing to release."""
