"""Claim clusters Q and their impact I(q) (paper, Claim Clusters and Impact)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from vah.world import Grid


@dataclass(frozen=True)
class Cluster:
    """A maximal 4-connected cluster q of X with its impact I(q) (fixed at t_H)."""

    id: int
    cells: frozenset[int]
    impact: int


def clusters(
    grid: Grid, claim: Iterable[int], trajectory_cells: set[int], first_id: int = 0
) -> list[Cluster]:
    """Partition X into maximal 4-connected clusters, ordered by their smallest cell;
    I(q) = 1 when q meets a remaining trusted trajectory at t_H, else 0. Ids count
    from ``first_id`` (a later claim's clusters follow the earlier ones')."""
    left = set(claim)
    out: list[Cluster] = []
    for seed in sorted(left):
        if seed not in left:
            continue
        comp = {seed}
        stack = [seed]
        left.discard(seed)
        while stack:
            c = stack.pop()
            for nb in grid.neighbours[c]:
                if nb in left:
                    left.discard(nb)
                    comp.add(nb)
                    stack.append(nb)
        cells = frozenset(comp)
        out.append(Cluster(first_id + len(out), cells, 1 if cells & trajectory_cells else 0))
    return out
