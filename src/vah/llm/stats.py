"""Counters of an LLM component (verifier or operator), reported as run metrics."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from vah.llm.base import Exchange


@dataclass
class LLMStats:
    """What an LLM component did.

    ``calls``: decisions asked of the component (one per verifier call / message);
    ``attempts``: requests sent (first asks plus repairs); ``invalid_answers``:
    answers rejected by parsing or by the rules; ``fallbacks``: decisions handed
    to the deterministic implementation; ``transport_errors``: exchanges that
    failed after the client's retries; tokens and latency sum over all exchanges.
    """

    calls: int = 0
    attempts: int = 0
    invalid_answers: int = 0
    fallbacks: int = 0
    transport_errors: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    total_tokens: int = 0
    latency_s: float = 0.0

    def add_exchange(self, ex: Exchange) -> None:
        """Account for one exchange (tokens, latency; failures counted as transport errors)."""
        self.prompt_tokens += ex.prompt_tokens
        self.completion_tokens += ex.completion_tokens
        self.total_tokens += ex.total_tokens
        self.latency_s += ex.latency_s

    def metrics(self, prefix: str = "llm_") -> dict[str, float | int]:
        """Flat metrics: ``llm_calls``, ``llm_attempts``, ``llm_invalid_answers``,
        ``llm_fallbacks``,
        ``llm_transport_errors``, ``llm_prompt_tokens``, ``llm_completion_tokens``,
        ``llm_total_tokens``,
        ``llm_latency_s``, plus ``tokens`` (= total tokens) and ``latency`` (= seconds), the names
        of
        the sweep's LLM columns."""
        out: dict[str, float | int] = {
            f"{prefix}{k}": (round(v, 6) if isinstance(v, float) else v)
            for k, v in asdict(self).items()
        }
        out["tokens"] = self.total_tokens
        out["latency"] = round(self.latency_s, 6)
        return out
