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

from vah.files import depth, limit
from vah.llm.errors import AnswerError, EmptyAnswer, InvalidJSON, NoJSON, TruncatedAnswer

Kind = Literal["ok", "empty", "truncated", "no_json", "invalid_json"]

_FENCE = re.compile(r"```[ \t]*([A-Za-z0-9_-]*)[ \t]*\r?\n?(.*?)```", re.DOTALL)
_ERRORS: dict[str, type[AnswerError]] = {
    "empty": EmptyAnswer,
    "truncated": TruncatedAnswer,
    "no_json": NoJSON,
    "invalid_json": InvalidJSON,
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


def _loads(text: str) -> Any:
    """``json.loads`` whose every failure is a ``JSONDecodeError`` (deep nesting and 5,000-digit
    numbers raise other errors), and whose value is at most VAH_MAX_JSON_DEPTH deep."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        raise
    except RecursionError:
        raise json.JSONDecodeError("nested too deeply", text, 0) from None
    except ValueError as err:
        raise json.JSONDecodeError(str(err)[:100], text, 0) from None
    _check_depth(value, text)
    return value


def _check_depth(value: Any, text: str) -> None:
    cap = limit("json_depth")
    if depth(value) > cap:
        raise json.JSONDecodeError(f"nested deeper than {cap} levels", text, 0)


def _skip_balanced(text: str, i: int) -> int:
    """Index just past the bracket that closes the one at ``i`` (or the end): a failed value's
    span."""
    depth, in_str, esc = 0, False, False
    for j in range(i, len(text)):
        ch = text[j]
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "{[":
            depth += 1
        elif ch in "}]":
            depth -= 1
            if depth == 0:
                return j + 1
    return len(text)


def _decode_first(text: str) -> tuple[Any, str] | None:
    """The first JSON object (else array) embedded in ``text``, or the decoder's error if none
    decodes.

    A value that fails to decode is skipped whole, so a truncated object never yields
    one of its inner objects as the answer.
    """
    decoder = json.JSONDecoder()
    first_error = ""
    found: Any = None
    i = 0
    while i < len(text):
        if text[i] not in "{[":
            i += 1
            continue
        try:
            try:
                value, end = decoder.raw_decode(text, i)
            except RecursionError:
                raise json.JSONDecodeError("nested too deeply", text, i) from None
            except json.JSONDecodeError:
                raise
            except ValueError as verr:
                raise json.JSONDecodeError(str(verr)[:100], text, i) from None
            _check_depth(value, text)
        except json.JSONDecodeError as err:
            first_error = first_error or f"{err.msg} at character {err.pos}"
            i = _skip_balanced(text, i)
            continue
        if isinstance(value, dict):
            return value, ""
        if found is None:
            found = value
        i = end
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
        return JSONOutcome(
            "truncated",
            problem="the answer was cut off at the token limit (finish reason "
            "'length'); answer with the JSON object only, without long explanations",
        )
    if not text:
        return JSONOutcome(
            "empty",
            problem="the answer was empty; reply with the JSON object in the message content",
        )
    try:
        return JSONOutcome("ok", _loads(text))
    except json.JSONDecodeError as err:
        whole_error = f"{err.msg} at character {err.pos}"
    for m in _FENCE.finditer(text):
        try:
            return JSONOutcome("ok", _loads(m.group(2).strip()))
        except json.JSONDecodeError:
            continue
    embedded = _decode_first(text)
    if embedded is None:
        return JSONOutcome(
            "no_json", problem="the answer contains no JSON object; reply with one JSON object only"
        )
    value, error = embedded
    if error:
        return JSONOutcome(
            "invalid_json",
            problem=f"the answer is not valid JSON ({error or whole_error}); "
            "reply with one valid JSON object only",
        )
    return JSONOutcome("ok", value)
