"""Claims: the four categories, clusters and impact, the message and the operator."""

from vah.claims.clusters import Cluster, clusters
from vah.claims.generators import (
    CATEGORIES,
    ClaimDraw,
    ClaimState,
    draw_claim,
    feasible_jobs,
    mixed_pairs,
)

__all__ = [
    "CATEGORIES",
    "ClaimDraw",
    "ClaimState",
    "Cluster",
    "clusters",
    "draw_claim",
    "feasible_jobs",
    "mixed_pairs",
]
from vah.claims.operator import (  # noqa: E402
    CompromisedOperator,
    OperatorResult,
    compose_message,
    parse_cells,
)
from vah.claims.operators import OPERATORS  # noqa: E402

__all__ += ["OPERATORS", "CompromisedOperator", "OperatorResult", "compose_message", "parse_cells"]
