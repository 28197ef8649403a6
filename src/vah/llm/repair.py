"""Ask for a JSON answer of a pydantic model until it passes parsing and the rules.

The loop behind the LLM operator and the LLM verification module: one fresh
conversation per decision; a parse error or rule violation is sent back to the
model with the list of problems, for at most ``cfg.max_attempts`` answers. A
transport failure ends the loop at once: retrying the transport is the client's
job (``max_retries``), not this loop's. A replay `CassetteMiss` is never
swallowed, so a replay can never silently diverge from its recording.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from pydantic import BaseModel, ValidationError

from vah.llm.base import ChatBackend, ChatRequest, Exchange, Message
from vah.llm.config import LLMConfig
from vah.llm.errors import CassetteMiss, LLMError
from vah.llm.jsonx import extract_json
from vah.llm.stats import LLMStats

T = TypeVar("T", bound=BaseModel)


def _strict_compatible(node: Any) -> bool:
    """Whether a schema fits OpenAI's strict mode: every object closed and all its properties
    required."""
    if isinstance(node, dict):
        if "prefixItems" in node or "default" in node:
            return False
        if node.get("type") == "object" and (
            node.get("additionalProperties") is not False
            or set(node.get("required", [])) != set(node.get("properties", {}))
        ):
            return False
        return all(_strict_compatible(v) for v in node.values())
    if isinstance(node, list):
        return all(_strict_compatible(v) for v in node)
    return True


def json_schema_format(model: type[BaseModel], name: str) -> dict[str, Any]:
    """``response_format`` asking for JSON that follows ``model``'s JSON schema.

    ``strict`` is set only when the schema fits OpenAI's strict subset (OpenAI rejects
    a strict schema with optional fields; vLLM, Ollama and llama.cpp enforce the schema
    either way).
    """
    schema = model.model_json_schema()
    return {
        "type": "json_schema",
        "json_schema": {"name": name, "schema": schema, "strict": _strict_compatible(schema)},
    }


def pydantic_problems(err: ValidationError) -> list[str]:
    """One readable line per pydantic error, e.g. ``roles.0.role: Input should be 'Verify' ...``."""
    return [f"{'.'.join(str(p) for p in e['loc']) or 'answer'}: {e['msg']}" for e in err.errors()]


def clip(text: str, limit: int) -> str:
    """``text`` cut to ``limit`` characters, saying how much was left out."""
    if len(text) <= limit:
        return text
    return text[:limit] + f" ... [{len(text) - limit:,} more characters cut]"


def repair_message(problems: Sequence[str], limit: int | None = None) -> str:
    """The user turn that sends the problems back (at most ``limit`` characters of them)."""
    lines = "\n".join(f"- {p}" for p in problems)
    if limit is not None:
        lines = clip(lines, limit)
    return (
        f"Your answer was rejected because of these problems:\n{lines}\n"
        "Reply again with the complete corrected JSON object only, following the same format."
    )


@dataclass
class RepairOutcome(Generic[T]):
    """How a decision went: ``value`` when some attempt was valid, else the last problems or the
    error."""

    value: T | None = None
    attempts: int = 0
    problems: list[str] = field(default_factory=list)
    error: LLMError | None = None  # transport failure that ended the loop
    exchanges: list[Exchange] = field(default_factory=list)
    history: list[list[str]] = field(default_factory=list)  # problems of each rejected attempt
    # every attempt as the trace records it: attempt, raw answer (cut), and its problems or
    # transport error
    log: list[dict[str, Any]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.value is not None


def ask_until_valid(
    backend: ChatBackend,
    cfg: LLMConfig,
    messages: Sequence[Message],
    answer_model: type[T],
    validate: Callable[[T], list[str]],
    stats: LLMStats,
    *,
    purpose: str,
    schema_name: str,
) -> RepairOutcome[T]:
    """Run the bounded repair loop; counts calls, attempts, invalid answers and transport errors in
    ``stats``."""
    stats.calls += 1
    convo: list[Message] = [dict(m) for m in messages]
    fmt = json_schema_format(answer_model, schema_name)
    out: RepairOutcome[T] = RepairOutcome()
    for attempt in range(1, cfg.max_attempts + 1):
        stats.attempts += 1
        out.attempts = attempt
        try:
            ex = backend.complete(ChatRequest(tuple(convo), fmt, attempt, purpose))
        except CassetteMiss:
            raise
        except LLMError as err:
            stats.transport_errors += 1
            failed = getattr(err, "exchange", None)
            if failed is not None:
                stats.add_exchange(failed)
                out.exchanges.append(failed)
            out.error = err
            out.log.append(
                {
                    "attempt": attempt,
                    "error": clip(str(err), cfg.max_feedback_chars),
                    "error_type": type(err).__name__,
                }
            )
            return out
        stats.add_exchange(ex)
        out.exchanges.append(ex)
        content = ex.content if isinstance(ex.content, str) else ""
        if len(content) > cfg.max_answer_chars:
            # never parsed nor echoed whole: a huge answer would grow every later request
            problems = [
                f"the answer has {len(content):,} characters, over the limit of "
                f"{cfg.max_answer_chars:,}; reply with the JSON object only"
            ]
        else:
            problems = _check(ex, answer_model, validate, out)
        out.log.append(
            {
                "attempt": attempt,
                "answer": clip(content, cfg.max_feedback_chars),
                "valid": not problems,
                "problems": problems_cut(problems, cfg.max_feedback_chars),
            }
        )
        if not problems:
            return out
        stats.invalid_answers += 1
        out.problems = problems_cut(problems, cfg.max_feedback_chars)
        out.history.append(out.problems)
        convo += [
            {
                "role": "assistant",
                "content": clip(content, cfg.max_feedback_chars) or "(empty answer)",
            },
            {"role": "user", "content": repair_message(problems, cfg.max_feedback_chars)},
        ]
    return out


def problems_cut(problems: Sequence[str], limit: int) -> list[str]:
    """The first problems whose text fits in ``limit`` characters (at least one, itself cut)."""
    out: list[str] = []
    used = 0
    for p in problems:
        if out and used + len(p) > limit:
            out.append(f"... {len(problems) - len(out)} more problem(s)")
            break
        out.append(clip(p, limit))
        used += len(p)
    return out


def _check(
    ex: Exchange, answer_model: type[T], validate: Callable[[T], list[str]], out: RepairOutcome[T]
) -> list[str]:
    """Problems of one answer (empty when valid, then ``out.value`` is set)."""
    got = extract_json(ex.content, ex.finish_reason)
    if not got.ok:
        return [got.problem]
    try:
        value = answer_model.model_validate(got.value)
    except ValidationError as err:
        return ["the JSON does not follow the answer schema"] + pydantic_problems(err)
    problems = list(validate(value))
    if not problems:
        out.value = value
    return problems
