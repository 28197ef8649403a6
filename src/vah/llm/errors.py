"""Typed failures of the LLM layer, all under `vah.errors.LLMError`.

Transport failures (after the client's own retries) and unusable answers are
kept apart: the repair loops re-ask only after an unusable answer, never after
a transport failure (retrying the transport is the client's job).
"""

from __future__ import annotations

from vah.errors import CassetteMiss, LLMError

__all__ = [
    "AnswerError",
    "CassetteMiss",
    "EmptyAnswer",
    "InvalidAnswer",
    "InvalidJSON",
    "LLMConnectionError",
    "LLMError",
    "LLMHTTPError",
    "LLMProtocolError",
    "LLMTimeout",
    "LLMTransportError",
    "NoJSON",
    "TruncatedAnswer",
]


class LLMTransportError(LLMError):
    """The exchange itself failed (connection, HTTP status, timeout) after the client's retries."""


class LLMConnectionError(LLMTransportError):
    """The server could not be reached."""


class LLMTimeout(LLMTransportError):
    """The server did not answer within the configured timeout."""


class LLMHTTPError(LLMTransportError):
    """The server answered with an HTTP error status."""

    def __init__(self, message: str, status: int | None = None) -> None:
        super().__init__(message)
        self.status = status


class LLMProtocolError(LLMTransportError):
    """The server answered 200 with something that is not a chat completion."""


class AnswerError(LLMError):
    """The server answered, but the content is unusable."""


class EmptyAnswer(AnswerError):
    """The answer has no content (some servers put everything into the reasoning field)."""


class TruncatedAnswer(AnswerError):
    """The answer stopped at the token limit (finish reason 'length')."""


class NoJSON(AnswerError):
    """The answer contains no JSON value at all."""


class InvalidJSON(AnswerError):
    """The answer looks like JSON but does not parse."""


class InvalidAnswer(AnswerError):
    """Every attempt gave an invalid answer and the config says ``on_invalid='fail'``."""

    def __init__(self, message: str, problems: list[str] | None = None) -> None:
        super().__init__(message)
        self.problems = list(problems or [])
