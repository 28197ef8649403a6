"""Planner speed (issues 2 and 12): fleet plans, and the ten fixed MAPF instances.

1. The median time of prioritized planning of all robots from t = 0 (pickup ->
   drop-off, two legs) on the default 48 x 28 layout with 12 robots and on the
   MovingAI map warehouse-10-20-10-2-1 with 100 robots, plus node expansions.
2. With ``--instances``: the ten one-shot instances of ``../shared/bench``
   (start -> goal, then hold), sum of costs (SoC = sum of arrival times after
   which the agent never leaves its goal) and median CPU time per instance, beside
   the C++ ECBS (w = 1.5) figures of that directory's README.

    python benchmarks/bench_planner.py [--maps-dir ../shared/maps] [--repeat 15]
    python benchmarks/bench_planner.py --instances [--bench-dir ../shared/bench] [--repeat 5]
        [--weight 1.5]

Timings are CPU seconds (``time.process_time``) on a shared machine: noisy, compare
them only as ratios measured on one machine.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import time
from pathlib import Path

from vah.planning import STATS, Request, plan_fleet
from vah.world import allocate, load_layout, read_map


def bench(layout, robots: int, repeat: int) -> tuple[float, float, int]:
    alloc = allocate(layout, robots)
    reqs = [Request(i, alloc.starts[i], 0, (j.pickup, j.dropoff)) for i, j in enumerate(alloc.jobs)]
    plan_fleet(layout.grid, reqs)  # warm the distance caches, as a sweep does
    times = []
    STATS["expanded"] = 0
    for _ in range(repeat):
        t = time.process_time()
        plan_fleet(layout.grid, reqs)
        times.append(time.process_time() - t)
    return (
        statistics.median(times),
        STATS["expanded"] / max(sum(times), 1e-9),
        STATS["expanded"] // repeat,
    )


def ecbs_reference(bench_dir: Path) -> dict[str, tuple[int, float]]:
    """instance -> (ECBS SoC, ECBS seconds) from the bench README's table."""
    out = {}
    readme = bench_dir / "README.md"
    if readme.exists():
        for line in readme.read_text().splitlines():
            m = re.match(
                r"\|\s*(\S+)\s*\|\s*\d+\s*\|\s*(\d+)\s*\|\s*\d+\s*\|\s*([\d.]+)\s*\|", line
            )
            if m:
                out[m.group(1)] = (int(m.group(2)), float(m.group(3)))
    return out


def instances(bench_dir: Path, maps_dir: Path, repeat: int, weight: float = 1.0) -> list[dict]:
    ref = ecbs_reference(bench_dir)
    rows = []
    grids: dict[str, object] = {}
    for path in sorted(bench_dir.glob("*.json")):
        data = json.loads(path.read_text())
        mp = bench_dir / data["map"]
        if not mp.exists():
            mp = maps_dir / data["map"]
        if data["map"] not in grids:
            grids[data["map"]] = read_map(mp)
        g = grids[data["map"]]
        reqs = [
            Request(i, g.id(tuple(a["start"])), 0, (g.id(tuple(a["goal"])),))
            for i, a in enumerate(data["agents"])
        ]
        plan_fleet(g, reqs, weight=weight)  # warm the distance caches
        times = []
        for _ in range(repeat):
            t = time.process_time()
            out = plan_fleet(g, reqs, weight=weight)
            times.append(time.process_time() - t)
        soc = sum(tr.end for tr in out.values())
        e_soc, e_s = ref.get(path.stem, (0, float("nan")))
        rows.append(
            {
                "instance": path.stem,
                "agents": len(reqs),
                "soc": soc,
                "min_s": min(times),
                "median_s": statistics.median(times),
                "ecbs_soc": e_soc,
                "ecbs_s": e_s,
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    here = Path(__file__).resolve().parent
    ap.add_argument("--maps-dir", default=str(here.parent.parent / "shared" / "maps"))
    ap.add_argument("--bench-dir", default=str(here.parent.parent / "shared" / "bench"))
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument(
        "--instances", action="store_true", help="the ten fixed instances beside C++ ECBS"
    )
    ap.add_argument(
        "--weight",
        type=float,
        default=1.0,
        help="search weight: 1 the exact planner, 1.5 the bounded one (RunConfig.planner)",
    )
    a = ap.parse_args()
    if a.instances:
        rows = instances(Path(a.bench_dir), Path(a.maps_dir), a.repeat, a.weight)
        print(
            "| instance | agents | vah SoC | ECBS SoC | SoC ratio | vah CPU s (min / median) "
            "| ECBS s | time ratio |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in rows:
            print(
                f"| {r['instance']} | {r['agents']} | {r['soc']} | {r['ecbs_soc']} "
                f"| {r['soc'] / max(r['ecbs_soc'], 1):.3f} "
                f"| {r['min_s']:.4f} / {r['median_s']:.4f} | {r['ecbs_s']} "
                f"| {r['median_s'] / r['ecbs_s']:.2g} |"
            )
        return
    med, rate, exp = bench(load_layout(), 12, a.repeat)
    print(
        f"default 48x28, 12 robots: median {med * 1e3:.2f} ms per fleet plan "
        f"(target <= 10 ms), {exp} expansions, {rate:,.0f} expansions/s"
    )
    mp = Path(a.maps_dir) / "warehouse-10-20-10-2-1.map"
    if mp.exists():
        lay = load_layout(mp, robots=100, seed=0)
        med, rate, exp = bench(lay, 100, max(3, a.repeat // 3))
        print(
            f"warehouse-10-20-10-2-1, 100 robots: median {med:.3f} s per fleet plan "
            f"(target <= 1.5 s), {exp} expansions, {rate:,.0f} expansions/s"
        )
    else:
        print(f"(skipped the MovingAI map: {mp} not found)")


if __name__ == "__main__":
    main()
