"""Partly true claims (the paper's future work "partially valid claims"; ``--true-fraction p``).

With probability p each claimed cell is a real obstacle that appears in the ground
truth at t_H. The draw comes from its own random stream (split from the run's seed
by the runner), so p = 0 consumes nothing and changes nothing. Like the claim
generators, an inadmissible draw is redrawn and counted: a real cell is never under
a robot, and the real cells never seal a remaining job for good (every robot must
still reach its pickup and drop-off with the real cells and parked robots as walls)
nor cut any free cell off from the rest of the map (so every claimed cell that is not
real can still be reached and observed).
The claimed set X itself is never changed.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from vah.claims.generators import ClaimState, feasible_jobs
from vah.errors import ClaimError
from vah.world import morph

#: The counted cause of a redraw of the real cells (the prefix tells it from a claim redraw).
SEALS = "real cells seal a remaining job"
ENCLOSES = "real cells enclose free cells"


def _components(st: ClaimState, walls: frozenset[int]) -> int:
    g = st.grid
    free = np.frombuffer(g.blocked, dtype=np.uint8) == 0
    if walls:
        free = free.copy()
        free[np.fromiter(walls, dtype=np.int64, count=len(walls))] = False
    return int(morph.label(free.reshape(g.height, g.width))[1])


@dataclass
class RealDraw:
    cells: frozenset[int]
    redraws: dict[str, int] = field(default_factory=dict)
    draws: int = 1


def draw_real(
    claim: frozenset[int], st: ClaimState, p: float, rng: np.random.Generator, budget: int = 500
) -> RealDraw:
    """Each cell of ``claim`` is real with probability ``p`` (one uniform per cell, in
    cell order); redraw while the real cells seal a remaining job. ``p = 0`` draws
    nothing from ``rng``. With repeated claims ``st.taken`` holds the real cells of the
    earlier claims: walls for both tests. Raises `ClaimError` after ``budget`` draws (Kill at p = 1
    seals by construction)."""
    if p <= 0 or not claim:
        return RealDraw(frozenset(), {}, 0)
    occupied = set(st.pos)
    cells = [c for c in sorted(claim) if c not in occupied]  # never under a robot
    causes: Counter[str] = Counter()
    base = _components(st, st.taken)  # st.taken: real cells of earlier claims (repeated claims)
    for attempt in range(1, budget + 1):
        u = rng.random(len(cells))
        real = frozenset(c for c, x in zip(cells, u, strict=True) if x < p)
        if real and feasible_jobs(st, set(real)):
            causes[SEALS] += 1
            continue
        if real and _components(st, st.taken | real) != base:
            # a pocket of free cells cut off for good: its claimed cells could never be observed
            causes[ENCLOSES] += 1
            continue
        return RealDraw(real, dict(causes), attempt)
    raise ClaimError(
        f"no admissible set of real cells in {budget} draws at t_H={st.t_H} "
        f"(p={p}; causes: {dict(causes)})"
    )
