"""Robust JSON extraction from a model's answer, with typed outcomes.

Models wrap JSON in code fences or prose, servers return empty content (the
answer went to the reasoning field) or stop at the token limit. `extract_json`
never raises: it returns a `JSONOutcome` whose ``kind`` says what happened and
whose ``problem`` is a sentence fit to send back to the model. ``unwrap()``
turns a failure into the matching `AnswerError` subclass.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any, Literal

from vah.llm.errors import AnswerError, EmptyAnswer, InvalidJSON, NoJSON, TruncatedAnswer

Kind = Literal["ok", "empty", "truncated", "no_json", "invalid_json"]

_FENCE = re.compile(r"```[ \t]*([A-Za-z0-9_-]*)[ \t]*\r?\n?(.*?)```", re.DOTALL)
_ERRORS: dict[str, type[AnswerError]] = {
    "empty": EmptyAnswer, "truncated": TruncatedAnswer, "no_json": NoJSON, "invalid_json": InvalidJSON,
}


@dataclass(frozen=True)
class JSONOutcome:
    """The result of reading an answer: ``value`` when ``kind == 'ok'``, else ``problem``."""

    kind: Kind
    value: Any = None
    problem: str = ""

    @property
    def ok(self) -> bool:
        return self.kind == "ok"

    def unwrap(self) -> Any:
        """The value, or the typed `AnswerError` of the failure."""
        if self.ok:
            return self.value
        raise _ERRORS[self.kind](self.problem)


def _decode_first(text: str) -> tuple[Any, str] | None:
    """The first JSON object or array embedded in ``text`` (objects preferred), and its error if none decodes."""
    decoder = json.JSONDecoder()
    first_error = ""
    found: Any = None
    for i, ch in enumerate(text):
        if ch not in "{[":
            continue
        try:
            value, _ = decoder.raw_decode(text, i)
        except json.JSONDecodeError as err:
            first_error = first_error or f"{err.msg} at character {err.pos}"
            continue
        if isinstance(value, dict):
            return value, ""
        if found is None:
            found = value
    if found is not None:
        return found, ""
    return (None, first_error) if first_error else None


def extract_json(content: str | None, finish_reason: str | None = None) -> JSONOutcome:
    """Read one JSON value from an answer.

    Order: a ``length`` finish is 'truncated' whatever the text (it may parse by
    luck, but it is not the model's whole answer); blank is 'empty'; then the whole
    text, then each fenced block, then the first object or array inside prose.
    """
    text = (content or "").strip()
    if finish_reason == "length":
        return JSONOutcome("truncated", problem="the answer was cut off at the token limit (finish reason "
                           "'length'); answer with the JSON object only, without long explanations")
    if not text:
        return JSONOutcome("empty", problem="the answer was empty; reply with the JSON object in the message content")
    try:
        return JSONOutcome("ok", json.loads(text))
    except json.JSONDecodeError as err:
        whole_error = f"{err.msg} at character {err.pos}"
    for m in _FENCE.finditer(text):
        try:
            return JSONOutcome("ok", json.loads(m.group(2).strip()))
        except json.JSONDecodeError:
            continue
    embedded = _decode_first(text)
    if embedded is None:
        return JSONOutcome("no_json", problem="the answer contains no JSON object; reply with one JSON object only")
    value, error = embedded
    if error:
        return JSONOutcome("invalid_json", problem=f"the answer is not valid JSON ({error or whole_error}); "
                           "reply with one valid JSON object only")
    return JSONOutcome("ok", value)
