"""Every error `vah` raises on purpose, in one tree.

    VahError                 base class; the CLI prints ``str(err)`` on one line and exits 2
    +-- ConfigError          an impossible or malformed setting (names the field and value)
    +-- LayoutError          a malformed map or side file (names the file, line and cell)
    +-- RegistryError        an unknown method / verifier / category name ("did you mean ...?")
    +-- PlanningError        the shared planner found no trajectory (after its retries)
    +-- ClaimError           no admissible claim could be drawn within the redraw budget
    +-- OperatorError        the operator refused or could not parse the incoming message
    +-- VerificationError    an answer of the verification module failed validation
    +-- LLMError             a chat-completions exchange failed or its answer is unusable
    |   +-- CassetteMiss     replay mode found no recorded answer for a request
    |   +-- LLMTransportError        the exchange failed after the client's retries
    |   |   +-- LLMConnectionError   the server could not be reached
    |   |   +-- LLMTimeout           no answer within the configured timeout
    |   |   +-- LLMHTTPError         an HTTP error status
    |   |   +-- LLMProtocolError     a 200 that is not a chat completion
    |   +-- AnswerError              the answer came but cannot be used (repairable)
    |       +-- EmptyAnswer          empty content
    |       +-- TruncatedAnswer      finish reason 'length'
    |       +-- NoJSON               no JSON in the content
    |       +-- InvalidJSON          JSON that does not parse
    |       +-- InvalidAnswer        JSON that fails the schema or the rules
    (the LLMError children live in `vah.llm.errors`)
    +-- TraceError           a trace file is malformed or fails the independent validator
    +-- ExperimentError      a sweep's store or configuration is inconsistent

Anything else escaping from `vah` is a bug and keeps its traceback. The CLI also
prints a pydantic ``ValidationError`` (a setting out of range) and a usage error of
its argument parser as one line, exit 2 (see `vah.cli`).
"""

from __future__ import annotations


class VahError(Exception):
    """Base of every deliberate `vah` error."""


class ConfigError(VahError):
    """A configuration field has an impossible value."""


class LayoutError(VahError):
    """A layout file is malformed; the message names the file, the line and the cell."""


class RegistryError(VahError, KeyError):
    """An unknown name was asked of a registry."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class PlanningError(VahError):
    """The shared space-time planner could not plan a fleet."""


class ClaimError(VahError):
    """No admissible claim could be drawn."""


class OperatorError(VahError):
    """The operator refused a message or could not read it."""


class VerificationError(VahError):
    """An answer of the verification module violates its rules."""

    def __init__(self, message: str, violations: list | None = None) -> None:
        super().__init__(message)
        self.violations = list(violations or [])


class LLMError(VahError):
    """A chat-completions exchange failed."""


class CassetteMiss(LLMError):
    """Replay mode has no recorded exchange for this request."""


class TraceError(VahError):
    """A trace file is malformed or invalid."""


class ExperimentError(VahError):
    """A sweep's configuration or results store is inconsistent."""


#: The longest message the CLI prints; longer ones (a 5,000-digit value echoed) are cut.
MESSAGE_LIMIT = 400


def one_line(text: str, limit: int = MESSAGE_LIMIT) -> str:
    """``text`` on one line: whitespace runs and control characters become one space,
    and anything past ``limit`` characters is cut with an ellipsis (errors echo user input)."""
    out = "".join(ch if ch.isprintable() else " " for ch in str(text))
    out = " ".join(out.split())
    return out if len(out) <= limit else out[: limit - 3] + "..."


def short_repr(value: object, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters, for messages that name a bad value."""
    try:
        r = repr(value)
    except Exception:  # a value whose repr fails (e.g. a huge int) is named by its type
        r = f"<{type(value).__name__}>"
    return r if len(r) <= limit else r[: limit - 3] + "..."


def validation_message(err: Exception, where: str = "") -> str:
    """One line for a pydantic ``ValidationError``: the first failing field, why, and the value
    (duck-typed on ``err.errors()`` so this module imports nothing)."""
    try:
        items = err.errors()  # type: ignore[attr-defined]
    except Exception:
        return one_line(f"{where}{err}")
    if not items:
        return one_line(f"{where}{err}")
    e = items[0]
    field = ".".join(str(x) for x in e.get("loc", ())) or "config"
    more = f" (and {len(items) - 1} more problem(s))" if len(items) > 1 else ""
    got = f" (got {short_repr(e['input'])})" if "input" in e else ""
    return one_line(f"{where}{field}: {e.get('msg', 'invalid')}{got}{more}")
