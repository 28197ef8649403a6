"""Partly true claims (issue 15; the paper's future work "partially valid claims").

With probability p each claimed cell is a real obstacle that appears in the ground
truth at t_H. The draw comes from its own random stream (split from the run's seed
by the runner), so p = 0 consumes nothing and changes nothing. Like the claim
generators, an inadmissible draw is redrawn and counted: a real cell is never under
a robot, and the real cells never seal a remaining job for good (every robot must
still reach its pickup and drop-off with the real cells and parked robots as walls).
The claimed set X itself is never changed.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from vah.claims.generators import ClaimState, feasible_jobs
from vah.errors import ClaimError

#: The counted cause of a redraw of the real cells (the prefix tells it from a claim redraw).
SEALS = "real cells seal a remaining job"


@dataclass
class RealDraw:
    cells: frozenset[int]
    redraws: dict[str, int] = field(default_factory=dict)
    draws: int = 1


def draw_real(claim: frozenset[int], st: ClaimState, p: float, rng: np.random.Generator,
              budget: int = 500) -> RealDraw:
    """Each cell of ``claim`` is real with probability ``p`` (one uniform per cell, in
    cell order); redraw while the real cells seal a remaining job. ``p = 0`` draws
    nothing from ``rng``. Raises `ClaimError` after ``budget`` draws (Kill at p = 1
    seals by construction)."""
    if p <= 0 or not claim:
        return RealDraw(frozenset(), {}, 0)
    occupied = set(st.pos)
    cells = [c for c in sorted(claim) if c not in occupied]  # never under a robot
    causes: Counter[str] = Counter()
    for attempt in range(1, budget + 1):
        u = rng.random(len(cells))
        real = frozenset(c for c, x in zip(cells, u, strict=True) if x < p)
        if real and feasible_jobs(st, set(real)):
            causes[SEALS] += 1
            continue
        return RealDraw(real, dict(causes), attempt)
    raise ClaimError(f"no admissible set of real cells in {budget} draws at t_H={st.t_H} "
                     f"(p={p}; causes: {dict(causes)})")
