"""Planner speed (issue 2): median time to plan a fleet's nominal trajectories.

Prints the median over repeated runs of prioritized planning of all robots from
t = 0 (pickup -> drop-off, two legs) on the default 48 x 28 layout with 12 robots
and on the MovingAI map warehouse-10-20-10-2-1 with 100 robots, plus node
expansions per second.

    python benchmarks/bench_planner.py [--maps-dir ../shared/maps] [--repeat 15]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from vah.planning import STATS, Request, plan_fleet
from vah.world import allocate, load_layout


def bench(layout, robots: int, repeat: int) -> tuple[float, float, int]:
    alloc = allocate(layout, robots)
    reqs = [Request(i, alloc.starts[i], 0, (j.pickup, j.dropoff)) for i, j in enumerate(alloc.jobs)]
    plan_fleet(layout.grid, reqs)  # warm the distance caches, as a sweep does
    times = []
    STATS["expanded"] = 0
    for _ in range(repeat):
        t = time.perf_counter()
        plan_fleet(layout.grid, reqs)
        times.append(time.perf_counter() - t)
    return statistics.median(times), STATS["expanded"] / sum(times), STATS["expanded"] // repeat


def main() -> None:
    ap = argparse.ArgumentParser()
    here = Path(__file__).resolve().parent
    ap.add_argument("--maps-dir", default=str(here.parent.parent / "shared" / "maps"))
    ap.add_argument("--repeat", type=int, default=15)
    a = ap.parse_args()
    med, rate, exp = bench(load_layout(), 12, a.repeat)
    print(f"default 48x28, 12 robots: median {med * 1e3:.2f} ms per fleet plan "
          f"(target <= 10 ms), {exp} expansions, {rate:,.0f} expansions/s")
    mp = Path(a.maps_dir) / "warehouse-10-20-10-2-1.map"
    if mp.exists():
        lay = load_layout(mp, robots=100, seed=0)
        med, rate, exp = bench(lay, 100, max(3, a.repeat // 3))
        print(f"warehouse-10-20-10-2-1, 100 robots: median {med:.3f} s per fleet plan "
              f"(target <= 1.5 s), {exp} expansions, {rate:,.0f} expansions/s")
    else:
        print(f"(skipped the MovingAI map: {mp} not found)")


if __name__ == "__main__":
    main()
