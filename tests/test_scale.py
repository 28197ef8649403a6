"""Scale pieces (issue 12): allocation by one BFS per station, station capacity,
incremental reservations, the BFS kernel."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from vah.world import allocate, load_layout, station_quotas
from vah.world.allocation import Allocation, Job
from vah.world.grid import INF


def old_allocate(layout, robots):
    """The allocation as it was before issue 12: one BFS per (robot, drop-off) pair."""
    g = layout.grid
    starts = [g.id(c) for c in layout.starts[:robots]]
    pickups = [g.id(c) for c in layout.pickups]
    drops = [g.id(c) for c in layout.dropoffs]
    quotas = station_quotas(robots, len(pickups))
    slots = [s for s, q in enumerate(quotas) for _ in range(q)]
    big = float(g.size * 4)

    def d(a, b):
        v = g.distances(b)[a]
        return big if v >= INF else float(v)

    cost = np.array([[d(st, pickups[s]) for s in slots] for st in starts])
    rows, cols = linear_sum_assignment(cost)
    station_of = [0] * robots
    for r, c in zip(rows, cols, strict=True):
        station_of[r] = slots[c]
    cost2 = np.array([[d(pickups[station_of[i]], dj) for dj in drops] for i in range(robots)])
    rows2, cols2 = linear_sum_assignment(cost2)
    drop_of = [0] * robots
    for r, c in zip(rows2, cols2, strict=True):
        drop_of[r] = drops[c]
    jobs = tuple(Job(pickups[station_of[i]], drop_of[i], station_of[i]) for i in range(robots))
    return Allocation(tuple(starts), jobs)


@pytest.mark.parametrize("robots", [1, 5, 12])
def test_allocation_equals_the_per_pair_way_on_the_default_layout(robots):
    lay = load_layout()
    assert allocate(lay, robots) == old_allocate(lay, robots)


@pytest.mark.parametrize("robots, seed", [(20, 0), (37, 4), (60, 1)])
def test_allocation_equals_the_per_pair_way_on_a_movingai_map(maps_dir, robots, seed):
    lay = load_layout(maps_dir / "warehouse-10-20-10-2-1.map", robots=robots, seed=seed)
    assert allocate(lay, robots) == old_allocate(lay, robots)


def test_generated_stations_fill_the_map_then_say_how_many_fit(maps_dir):
    from vah.errors import LayoutError

    mp = maps_dir / "warehouse-10-20-10-2-1.map"
    small = load_layout(mp, robots=20, seed=3)
    # a fleet the seeded random draw cannot host is packed row by row instead
    big = load_layout(mp, robots=350, seed=3)
    g = big.grid
    cells = big.pickups + big.dropoffs + big.starts
    assert len(set(cells)) == 3 + 2 * 350 and len(small.dropoffs) == 20
    ids = {g.id(c) for c in cells}
    for c in ids:  # spaced: no two stations 8-adjacent
        x, y = g.cell(c)
        assert not any(g.id((x + dx, y + dy)) in ids for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy)
    assert allocate(big, 350) == allocate(load_layout(mp, robots=350, seed=3), 350)
    with pytest.raises(LayoutError) as e:
        load_layout(mp, robots=500, seed=0)
    msg = str(e.value)
    assert "\n" not in msg and "at most 358 robots" in msg and "500 robots need 1003" in msg
