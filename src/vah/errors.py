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

Anything else escaping from `vah` is a bug and keeps its traceback.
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
