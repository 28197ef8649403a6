"""Planning order and search weight at t = 0 (issue 12): index order (what runs use)
against the robots nearest their pickup first, each with the exact search (w = 1) and
the bounded one (``--weights``, default 1,1.5: what ``RunConfig.planner`` picks), on a
MovingAI map.

Prints, per order, the CPU seconds of `plan_fleet`, the A* expansions, the sum of
costs and the makespan. Index order is what `Fleet.replan` does today; this measures
what the other order would change before anyone adopts it.

    python benchmarks/bench_order.py [--map ../shared/maps/warehouse-20-40-10-2-1.map]
        [--robots 500]
        [--weights 1,1.5] [--orders index,nearest]

CPU seconds on a shared machine are noisy: repeat for anything finer than a factor.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from vah.planning import STATS, Request, plan_fleet
from vah.world import allocate, load_layout

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--map", default=str(HERE.parent.parent / "shared" / "maps" / "warehouse-20-40-10-2-1.map")
    )
    ap.add_argument("--robots", type=int, default=500)
    ap.add_argument("--weights", default="1,1.5", help="comma-separated search weights (1 = exact)")
    ap.add_argument("--orders", default="index,nearest", help="comma-separated: index, nearest")
    a = ap.parse_args()
    lay = load_layout(a.map, robots=a.robots, seed=0)
    al = allocate(lay, a.robots)
    g = lay.grid
    reqs = [Request(i, al.starts[i], 0, (j.pickup, j.dropoff)) for i, j in enumerate(al.jobs)]
    near = sorted(range(len(reqs)), key=lambda i: (g.distances(al.jobs[i].pickup)[al.starts[i]], i))
    orders = {"index": ("index", list(range(len(reqs)))), "nearest": ("nearest pickup first", near)}
    for w in (float(x) for x in a.weights.split(",")):
        for key in a.orders.split(","):
            name, order = orders[key]
            STATS["expanded"] = 0
            t0 = time.process_time()
            plans = plan_fleet(g, [reqs[i] for i in order], weight=w)
            cpu = time.process_time() - t0
            soc = sum(tr.end for tr in plans.values())
            mk = max(tr.end for tr in plans.values())
            print(
                f"{Path(a.map).stem} N={a.robots} w={w:g} {name:22s} cpu {cpu:7.2f} s  "
                f"expanded {STATS['expanded']:>9,}  SoC {soc}  makespan {mk}",
                flush=True,
            )


if __name__ == "__main__":
    main()
