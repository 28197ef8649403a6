"""The operator's t = 0 allocation (paper, Compromised Operator / Threat Model; SPEC.md).

Each robot gets one pickup station s_i (N/3 robots per station, as evenly as
possible) and a unique drop-off g_i. The allocation is fixed per (layout, N) and
reused across methods and repetitions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vah.errors import LayoutError
from vah.world.grid import INF, Cell
from vah.world.layout import Layout
from vah.world.lsap import linear_sum_assignment


@dataclass(frozen=True)
class Job:
    """A pickup-and-delivery job p_i(0) -> s_i -> g_i, as cell ids."""

    pickup: int
    dropoff: int
    station: int  # index of the pickup station


@dataclass(frozen=True)
class Allocation:
    starts: tuple[int, ...]
    jobs: tuple[Job, ...]

    def __len__(self) -> int:
        return len(self.jobs)


def station_quotas(robots: int, stations: int) -> list[int]:
    """N/3 robots per station; the first ``N mod 3`` stations take one more."""
    q, r = divmod(robots, stations)
    return [q + (1 if s < r else 0) for s in range(stations)]


def allocate(layout: Layout, robots: int) -> Allocation:
    """Two exact assignments (scipy's Hungarian solver): robots to station slots by
    d(start, pickup), then drop-offs to robots by d(pickup, drop-off).

    The grid is 4-connected and undirected, so d(a, b) = d(b, a): both cost matrices
    come from one BFS per pickup station (3 in all), never one per drop-off -- with
    hundreds of drop-offs a per-pair lookup thrashed the distance cache (about N^2
    BFS runs). The costs, hence the assignments, are the same as per-pair BFS."""
    layout.check_fleet(robots)
    g = layout.grid
    starts = [g.id(c) for c in layout.starts[:robots]]
    pickups = [g.id(c) for c in layout.pickups]
    drops = [g.id(c) for c in layout.dropoffs]
    quotas = station_quotas(robots, len(pickups))
    slots = [s for s, q in enumerate(quotas) for _ in range(q)]
    big = float(g.size * 4)
    # row s: d(pickup s, c) for every cell c, unreachable = big
    dist = np.array([g.distances(p) for p in pickups], dtype=np.float64)
    dist[dist >= INF] = big
    # columns first: rows first would copy a (robots x cells) matrix
    cost = dist[:, np.array(starts, dtype=np.intp)][np.array(slots, dtype=np.intp)].T
    rows, cols = linear_sum_assignment(cost)
    station_of = [0] * robots
    for r, c in zip(rows, cols, strict=True):
        station_of[r] = slots[c]
    cost2 = dist[:, np.array(drops, dtype=np.intp)][np.array(station_of, dtype=np.intp)]
    rows2, cols2 = linear_sum_assignment(cost2)
    drop_of = [0] * robots
    for r, c in zip(rows2, cols2, strict=True):
        drop_of[r] = drops[c]
    slot_col = {s: slots.index(s) for s in set(slots)}
    drop_col = {d: k for k, d in enumerate(drops)}
    for i in range(robots):
        if cost[i, slot_col[station_of[i]]] >= big or cost2[i, drop_col[drop_of[i]]] >= big:
            raise LayoutError(f"{layout.source}: robot {i} cannot reach its pickup or drop-off")
    jobs = tuple(Job(pickups[station_of[i]], drop_of[i], station_of[i]) for i in range(robots))
    return Allocation(tuple(starts), jobs)


def describe(layout: Layout, alloc: Allocation) -> list[tuple[int, Cell, Cell, Cell]]:
    g = layout.grid
    return [
        (i, g.cell(alloc.starts[i]), g.cell(j.pickup), g.cell(j.dropoff))
        for i, j in enumerate(alloc.jobs)
    ]
