"""The operators by name (``RunConfig.operator``): ``compromised`` (the paper's setting) and
``llm``.

Kept apart from `vah.claims.operator` so that `vah.claims.llm_operator` can build on
the compromised operator's parsing without the two modules importing each other.
"""

from __future__ import annotations

from vah.claims.operator import CompromisedOperator
from vah.registry import Registry

OPERATORS = Registry("operator")
OPERATORS.register(
    "compromised", "accepts every well-formed claim (the paper's setting)", CompromisedOperator
)


def _llm_operator(cfg=None):
    """The LLM operator over ``cfg``'s endpoint (imported only when asked for: it needs the LLM
    client)."""
    from vah.claims.llm_operator import make_llm_operator
    from vah.llm import require_endpoint

    return make_llm_operator(require_endpoint(cfg, "operator"))


OPERATORS.register("llm", "an LLM reads the message and accepts or refuses it", _llm_operator)

__all__ = ["OPERATORS"]
