"""Planner core per component (issue 12): where a full VAH run spends its planner time.

1. A full ``vah.api.run`` (default: 100 robots on warehouse-10-20-10-2-1, mixed
   claims, VAH; ``--robots``/``--layout``/``--method``) with timers wrapped around the
   planner core: ``plan_path`` (calls/s, expansions/s; its time includes the distance
   maps it asks for), ``Grid.distances`` (hits and misses; a miss is a repaired map or a
   full BFS), ``Grid.distance_rows``, ``ReservationTable.reserve`` / ``release`` /
   ``copy``. The wrappers add their own overhead, so the run's CPU time is printed
   both with and without them.
2. The cost of one distance-map miss on that map: a full BFS (pure Python, scipy's
   ``shortest_path``, and the compiled breadth-first order when this code has it) and a
   map repaired from a cached one whose walls differ by k cells.
3. The cost of ``reserve`` + ``release`` per trajectory cell.

    python benchmarks/bench_planner_core.py [--repeat 3] [--robots 100] [--layout MAP]
    PYTHONPATH=/work/main/src python benchmarks/bench_planner_core.py  # another checkout

Every figure is the minimum over ``--repeat`` repetitions of CPU seconds
(``time.process_time``, or ``perf_counter`` for the sub-millisecond parts) on a shared
machine: noisy, compare only figures measured together.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from collections import defaultdict
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_MAP = HERE.parent.parent / "shared" / "maps" / "warehouse-10-20-10-2-1.map"


def run_once(layout: str, robots: int, method: str, timed: bool) -> dict[str, float]:
    """One full run; with ``timed`` the planner core is wrapped in CPU timers."""
    from vah import api
    from vah.planning import astar, reservations
    from vah.world import grid as grid_mod

    cfg = api.RunConfig(robots=robots, layout=layout, category="mixed", method=method)
    acc: dict[str, float] = defaultdict(float)
    undo = []
    if timed:
        clock = time.process_time

        def wrap(owner, name, label, miss=None):
            orig = getattr(owner, name)

            def timed_fn(*a, **k):
                t = clock()
                r = orig(*a, **k)
                acc[label + "_s"] += clock() - t
                acc[label + "_n"] += 1
                return r

            setattr(owner, name, timed_fn)
            undo.append((owner, name, orig))

        G = grid_mod.Grid
        R = reservations.ReservationTable
        wrap(G, "distance_rows", "distance_rows")
        wrap(G, "_bfs", "full_bfs")
        if hasattr(G, "_derive"):
            wrap(G, "_derive", "derive")
        wrap(G, "distances", "distances")
        wrap(R, "reserve", "reserve")
        wrap(R, "release", "release")
        wrap(R, "copy", "table_copy")
        # plan_path is imported by name into its callers: patch every module holding it
        orig_pp = astar.plan_path
        holders = [
            m for m in list(sys.modules.values()) if getattr(m, "plan_path", None) is orig_pp
        ]

        def pp(*a, **k):
            t = clock()
            r = orig_pp(*a, **k)
            acc["plan_path_s"] += clock() - t
            acc["plan_path_n"] += 1
            return r

        for m in holders:
            m.plan_path = pp  # type: ignore[attr-defined]
            undo.append((m, "plan_path", orig_pp))
    # a cold run each time: the runner caches layouts (their grids' distance maps) and
    # scenarios (the nominal run) in the process
    for mod, names in (
        ("vah.runner.scenario", ("_CACHE", "_LAYOUTS")),
        ("vah.sensing.visibility", ("_CACHE",)),
    ):
        for name in names:
            getattr(sys.modules[mod], name).clear()
    astar.STATS["expanded"] = 0
    t = time.process_time()
    try:
        api.run(cfg)
    finally:
        for owner, name, orig in reversed(undo):
            setattr(owner, name, orig)
    acc["run_s"] = time.process_time() - t
    acc["expanded"] = astar.STATS["expanded"]
    return dict(acc)


def bench_run(args) -> None:
    plain = min(
        run_once(args.layout, args.robots, args.method, False)["run_s"] for _ in range(args.repeat)
    )
    runs = [run_once(args.layout, args.robots, args.method, True) for _ in range(args.repeat)]
    keys = {k for r in runs for k in r}
    best = {k: min(r.get(k, 0.0) for r in runs) for k in keys}
    print(f"full run, {args.robots} robots, {Path(args.layout).stem}, {args.method}, mixed")
    print(f"  run CPU s: {plain:.2f} plain, {best['run_s']:.2f} timed (min of {args.repeat})")
    n, pt, ex = best["plan_path_n"], best["plan_path_s"], best["expanded"]
    print(
        f"  plan_path: {n:.0f} calls, {pt:.2f} s ({n / pt:.0f} calls/s), "
        f"{ex:.0f} expansions ({ex / pt:.0f}/s incl. its maps)"
    )
    print(
        f"  distances: {best['distances_n']:.0f} calls, {best['distances_s']:.2f} s; "
        f"{best['full_bfs_n']:.0f} full BFS {best['full_bfs_s']:.2f} s "
        f"({1e3 * best['full_bfs_s'] / max(1, best['full_bfs_n']):.2f} ms each)"
        + (
            f", {best['derive_n']:.0f} repair attempts {best['derive_s']:.2f} s "
            f"({1e3 * best['derive_s'] / max(1, best['derive_n']):.2f} ms each)"
            if "derive_n" in best
            else ""
        )
    )
    print(f"  distance_rows: {best['distance_rows_n']:.0f} calls, {best['distance_rows_s']:.2f} s")
    for k in ("reserve", "release", "table_copy"):
        if k + "_n" not in best:
            continue
        print(
            f"  {k}: {best[k + '_n']:.0f} calls, {best[k + '_s']:.2f} s "
            f"({1e6 * best[k + '_s'] / max(1, best[k + '_n']):.0f} us each)"
        )


def _tm(fn, items, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        for x in items:
            fn(x)
        best = min(best, (time.perf_counter() - t) / len(items))
    return best * 1e3


def bench_maps(args) -> None:
    import numpy as np
    from scipy.sparse.csgraph import shortest_path

    from vah.world import INF, read_map

    g = read_map(args.layout)
    rnd = random.Random(0)
    free = g.free_ids()
    walls = frozenset(rnd.sample(free, 100))
    goals = [q for q in rnd.sample(free, 40) if q not in walls]
    print(f"one distance map on {Path(args.layout).stem} ({g.width} x {g.height}, 100 walls), ms")
    ms = _tm(lambda q: g._bfs_python(q, walls), goals, args.repeat)
    print(f"  full BFS, pure Python:         {ms:.3f}")

    def sp(q):
        graph = g._walled_graph(walls, into=True, out=True)
        d = shortest_path(graph, method="D", unweighted=True, indices=q)
        d[np.isinf(d)] = INF
        return d.astype(np.int64).tolist()

    print(f"  full BFS, scipy shortest_path: {_tm(sp, goals, args.repeat):.3f}")
    if hasattr(g, "_bfs_array"):
        print(
            f"  full BFS, breadth-first order: "
            f"{_tm(lambda q: g._bfs_array(q, walls).tolist(), goals, args.repeat):.3f}"
        )
    ms = _tm(lambda q: g._bfs(q, walls), goals, args.repeat)
    print(f"  the grid's miss path (_bfs):   {ms:.3f}")
    roots, cols = goals[:20], rnd.sample(free, 300)

    def rows_dijkstra(_):
        graph = g._walled_graph(walls, into=True, out=False)
        d = shortest_path(graph, method="D", directed=True, unweighted=True, indices=roots)
        d = d[:, np.asarray(cols)]
        d[np.isinf(d)] = INF
        return d.astype(np.int64)

    ms_d = _tm(rows_dijkstra, [0], args.repeat * 5) / len(roots)

    def rows_cold(_):
        for name in ("_dist_cache", "_cold_cache", "_by_goal", "_arrays"):
            if hasattr(g, name):
                getattr(g, name).clear()  # every root a miss: the worst case
        g.distance_rows(roots, cols, walls)

    ms_g = _tm(rows_cold, [0], args.repeat * 5) / len(roots)
    print(
        f"  distance_rows per root (20 roots, 300 cols, no cached map): scipy Dijkstra "
        f"{ms_d:.3f}, grid {ms_g:.3f}"
    )
    if not hasattr(g, "_derive"):
        return
    for k in (1, 4, 16):
        cases = []
        for q in goals:
            g.distances(q, walls)
            flip = frozenset(rnd.sample(sorted(walls - {q}), k // 2) + rnd.sample(free, k - k // 2))
            cases.append((q, (walls ^ flip) - {q}))
        fails = sum(g._derive(q, w) is None for q, w in cases)
        ms = _tm(lambda c: g._derive(c[0], c[1]), cases, args.repeat)
        print(f"  repaired, walls differ by {k:2d}:  {ms:.3f} ({fails} of {len(cases)} gave up)")


def bench_table(args) -> None:
    from vah.planning import Request, ReservationTable, Trajectory, plan_fleet
    from vah.world import allocate, load_layout

    lay = load_layout(args.layout, robots=args.robots, seed=0)
    g = lay.grid
    al = allocate(lay, args.robots)
    reqs = [Request(i, al.starts[i], 0, (j.pickup, j.dropoff)) for i, j in enumerate(al.jobs)]
    fleet = list(plan_fleet(g, reqs).values())  # collision-free: the usual case
    rnd = random.Random(1)
    free = g.free_ids()
    walks = []  # random walks: they overlap, every state counted
    for _ in range(len(fleet)):
        c = rnd.choice(free)
        cells = [c]
        for _ in range(rnd.randint(50, 300)):
            nb = g.neighbours[cells[-1]]
            cells.append(cells[-1] if rnd.random() < 0.2 or not nb else rnd.choice(nb))
        walks.append(Trajectory(rnd.randint(0, 40), tuple(cells)))
    for name, trajs in (("a fleet plan", fleet), ("random walks", walks)):
        ncells = sum(len(t.cells) for t in trajs)
        best_r = best_x = float("inf")
        for _ in range(args.repeat):
            tab = ReservationTable(g.size)
            t = time.perf_counter()
            for tr in trajs:
                tab.reserve(tr)
            t1 = time.perf_counter()
            for tr in trajs:
                tab.release(tr)
            t2 = time.perf_counter()
            best_r, best_x = min(best_r, t1 - t), min(best_x, t2 - t1)
        print(
            f"reservation table, {name} ({len(trajs)} trajectories, {ncells} cells): reserve "
            f"{1e9 * best_r / ncells:.0f} ns/cell, release {1e9 * best_x / ncells:.0f} ns/cell"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", default=str(DEFAULT_MAP))
    ap.add_argument("--robots", type=int, default=100)
    ap.add_argument("--method", default="vah")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-run", action="store_true", help="only the micro-benchmarks")
    args = ap.parse_args()
    if not args.skip_run:
        bench_run(args)
    bench_maps(args)
    bench_table(args)


if __name__ == "__main__":
    main()
