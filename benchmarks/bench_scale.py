"""Scale curve (issue 12): CPU time and peak memory against fleet size N.

For each MovingAI map in ``--maps-dir`` and each N of ``--robots`` it measures

- ``planner``: generated stations + allocation + prioritized planning of every
  robot's pickup -> drop-off from t = 0 (what a run does before t_H), and
- ``nominal`` / ``naive`` / ``vah``: a full ``vah.api.run`` with ``--category``
  (mixed by default), whose trace is then checked by the validator,

each in its own subprocess (so peak RSS is per run and a run over ``--cap`` CPU
seconds is stopped and recorded as ``timeout``). It writes a CSV, a PNG plot
(log-log, CPU seconds against N) and prints a table with the fitted exponent k
of CPU ~ N^k per (map, method) over the completed runs.

    python benchmarks/bench_scale.py [--robots 50,100,200,500,1000]
        [--methods planner,nominal,naive,vah] [--maps warehouse-10-20-10-2-1,...]
        [--cap 300] [--out benchmarks/out/scale.csv] [--plot benchmarks/out/scale.png]
    python benchmarks/bench_scale.py --profile vah --robots 200 --maps warehouse-20-40-10-2-1

``--bfs`` times one BFS distance map, pure Python against scipy's csgraph.
``--profile M`` runs method M (or ``planner``) under cProfile instead (stopped
after ``--cap`` CPU seconds, reporting the part that ran) and prints where the
CPU time goes, by function and summed by package (methods, sim,
planning, verification, ...). Timings are CPU seconds of a shared 2-core
machine: noisy (repeat and take the minimum for anything finer than a factor).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
MAPS = ("warehouse-10-20-10-2-1", "warehouse-20-40-10-2-1")


def child(spec: dict) -> dict:
    """One measurement, run in a fresh process; returns the row's measured fields."""
    import resource

    import vah
    from vah import api

    if spec.get("gc", "tuned") == "tuned":
        vah.tune_gc()  # as the CLI and the sweep's workers do (README, Python API)
    from vah.planning import STATS, PlanFailure, Request, plan_fleet
    from vah.world import allocate, load_layout

    out: dict = {}
    t0 = time.process_time()
    if spec["method"] == "planner":
        lay = load_layout(spec["map"], robots=spec["robots"], seed=0)
        al = allocate(lay, spec["robots"])
        t1 = time.process_time()
        reqs = [Request(i, al.starts[i], 0, (j.pickup, j.dropoff)) for i, j in enumerate(al.jobs)]
        # the planner a run of this fleet selects (RunConfig.planner, default auto)
        weight = api.RunConfig(
            robots=spec["robots"], planner=spec.get("planner", "auto")
        ).plan_weight()
        out["planner"] = "exact" if weight == 1.0 else "bounded"
        try:
            plans = plan_fleet(lay.grid, reqs, weight=weight)
            out["status"] = "ok"
            out["soc"] = sum(tr.end for tr in plans.values())
            out["makespan"] = max(tr.end for tr in plans.values())
        except PlanFailure as err:
            out["status"] = "plan_failure"
            out["error"] = str(err)
        out["setup_cpu_s"] = round(t1 - t0, 3)
        out["expanded"] = STATS["expanded"]
    else:
        cfg = api.RunConfig(
            robots=spec["robots"],
            seed=spec["seed"],
            method=spec["method"],
            category=spec["category"],
            layout=spec["map"],
            record_plans=False,
            planner=spec.get("planner", "auto"),
        )
        out["planner"] = cfg.planner_kind()
        res = api.run(cfg)
        out["status"] = res.status
        out["error"] = res.error
        out["soc"] = res.metrics.get("soc")
        out["makespan"] = res.metrics.get("makespan")
        t1 = time.process_time()
        out["violations"] = len(api.validate_trace(res.trace))
        out["validate_cpu_s"] = round(time.process_time() - t1, 3)
        t0 += time.process_time() - t1  # the validator is not part of the run
    out["cpu_s"] = round(time.process_time() - t0, 3)
    out["peak_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return out


def measure(spec: dict, cap: float) -> dict:
    row = dict(spec)
    row["map"] = Path(spec["map"]).stem
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", json.dumps(spec)]
    try:
        # a CPU cap (RLIMIT_CPU) so a shared, loaded machine does not cut runs short
        p = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            timeout=cap * 4 + 60,
            preexec_fn=lambda: _limit_cpu(cap),
        )
    except subprocess.TimeoutExpired:
        row.update(status="timeout", cpu_s=None)
        return row
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or ["?"])[-1]
        timed_out = p.returncode < 0 or "CPU time limit" in p.stderr
        row.update(
            status="timeout" if timed_out else "error",
            cpu_s=cap if timed_out else None,
            error=None if timed_out else last,
        )
        return row
    row.update(json.loads(p.stdout.strip().splitlines()[-1]))
    return row


def _typed(r: dict) -> dict:
    """A CSV row with its numbers back as numbers (empty fields as None)."""
    out: dict = {}
    for k, v in r.items():
        if v == "":
            out[k] = None
        elif k in ("robots", "seed", "violations", "expanded", "soc", "makespan"):
            out[k] = int(float(v))
        elif k in ("cpu_s", "peak_mb", "setup_cpu_s", "validate_cpu_s"):
            out[k] = float(v)
        else:
            out[k] = v
    out.setdefault("gc", "tuned")  # (CSVs written before the column was)
    return out


def _limit_cpu(cap: float) -> None:
    import resource

    c = int(math.ceil(cap))
    resource.setrlimit(resource.RLIMIT_CPU, (c, c + 5))


def fit_exponent(rows: list[dict]) -> float | None:
    """Least-squares slope of log(cpu) against log(N) over the completed runs."""
    pts = [
        (math.log(r["robots"]), math.log(r["cpu_s"]))
        for r in rows
        if r.get("status") == "ok" and r.get("cpu_s") and r["cpu_s"] > 0
    ]
    if len(pts) < 2:
        return None
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return sum((x - mx) * (y - my) for x, y in pts) / sxx if sxx else None


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    keys = sorted({(r["map"], r["method"]) for r in rows})
    for mp, m in keys:
        pts = sorted(
            (r["robots"], r["cpu_s"])
            for r in rows
            if r["map"] == mp and r["method"] == m and r.get("status") == "ok" and r.get("cpu_s")
        )
        if not pts:
            continue
        k = fit_exponent([r for r in rows if r["map"] == mp and r["method"] == m])
        lab = f"{m}, {mp.replace('warehouse-', 'wh-')}" + (f" (N^{k:.2f})" if k is not None else "")
        ax.plot(
            [p[0] for p in pts],
            [p[1] for p in pts],
            marker="o",
            label=lab,
            linestyle="-" if "20-40" in mp else "--",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("robots N")
    ax.set_ylabel("CPU seconds")
    ax.set_title("vah scale curve (category mixed; planner = t=0 fleet plan)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def profile(spec: dict, top: int, cap: float) -> None:
    """cProfile one measurement in this process; print functions and packages."""
    import cProfile
    import pstats
    import signal

    class _Cap(Exception):
        pass

    def stop(*_):
        raise _Cap

    pr = cProfile.Profile()
    signal.signal(signal.SIGPROF, stop)
    signal.setitimer(signal.ITIMER_PROF, cap)  # CPU seconds, then stop where it is
    pr.enable()
    try:
        out = child(spec)
    except _Cap:
        out = {"status": f"stopped after {cap:.0f} CPU s (profile of the part that ran)"}
    finally:
        pr.disable()
        signal.setitimer(signal.ITIMER_PROF, 0)
    st = pstats.Stats(pr)
    total = sum(v[2] for v in st.stats.values())  # tottime
    print(f"# {spec['method']} N={spec['robots']} on {Path(spec['map']).stem}: {out}")
    print(f"# total profiled CPU {total:.1f} s (profiling inflates it; shares are what matter)")
    by_pkg: dict[str, float] = {}
    for (file, _line, _fn), v in st.stats.items():
        if "/vah/" in file:
            pkg = "vah." + file.split("/vah/", 1)[1].split("/")[0].removesuffix(".py")
        else:
            pkg = "(python/numpy/scipy)"
        by_pkg[pkg] = by_pkg.get(pkg, 0.0) + v[2]
    print("\nself time by package:")
    for pkg, s in sorted(by_pkg.items(), key=lambda x: -x[1])[:12]:
        print(f"  {pkg:28s} {s:8.2f} s  {100 * s / total:5.1f} %")
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][3])
    print(f"\ncumulative time, top {top} vah functions:")
    n = 0
    for (file, line, fn), v in rows:
        if "/vah/" not in file:
            continue
        where = file.split("/vah/", 1)[1]
        print(
            f"  {v[3]:8.2f} s cum {100 * v[3] / total:5.1f} %  self {v[2]:7.2f} s  calls "
            f"{v[1]:>9}  {where}:{line} {fn}"
        )
        n += 1
        if n >= top:
            break


def bench_bfs(maps: list[str]) -> None:
    """One distance map: the pure-Python BFS against scipy's (what Grid uses)."""
    import statistics

    from vah.world import read_map

    for mp in maps:
        g = read_map(mp)
        free = g.free_ids()
        goals = free[:: max(1, len(free) // 20)][:20]
        walls = frozenset(free[::50])
        for label, w in (("no walls", frozenset()), ("2 % walls", walls)):
            res = {}
            for name, fn in (("python", g._bfs_python), ("csgraph", g._bfs_csgraph)):
                fn(goals[0], w)  # build the scipy graph once
                times = []
                for q in goals:
                    t = time.process_time()
                    fn(q, w)
                    times.append(time.process_time() - t)
                res[name] = (min(times) * 1e3, statistics.median(times) * 1e3)
            print(
                f"{Path(mp).stem} ({g.width} x {g.height}), {label}: python "
                f"{res['python'][0]:.2f} / {res['python'][1]:.2f} ms, csgraph "
                f"{res['csgraph'][0]:.2f} / {res['csgraph'][1]:.2f} ms (min / median of 20 maps)"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps-dir", default=str(HERE.parent.parent / "shared" / "maps"))
    ap.add_argument("--maps", default=",".join(MAPS))
    ap.add_argument("--robots", default="50,100,200,500,1000")
    ap.add_argument("--methods", default="planner,nominal,naive,vah")
    ap.add_argument("--category", default="mixed")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--planner",
        default="auto",
        choices=["auto", "exact", "bounded"],
        help="RunConfig.planner of every run (auto: bounded from 100 robots)",
    )
    ap.add_argument(
        "--gc",
        default="tuned",
        choices=["tuned", "default"],
        help="the child's garbage collector: vah.tune_gc() as the CLI does, or Python's "
        "default thresholds (a library user's process that does not call it)",
    )
    ap.add_argument(
        "--cap", type=float, default=300.0, help="CPU seconds per run before it is stopped"
    )
    ap.add_argument("--out", default=str(HERE / "out" / "scale.csv"))
    ap.add_argument("--plot", default=str(HERE / "out" / "scale.png"))
    ap.add_argument("--profile", default=None, help="profile this method (or planner) instead")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--bfs", action="store_true", help="time one BFS distance map: python vs scipy")
    ap.add_argument(
        "--from-csv",
        default=None,
        help="comma-separated CSVs of earlier (e.g. parallel) runs: merge them into --out/--plot, "
        "no runs",
    )
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        print(json.dumps(child(json.loads(a.child))))
        return
    maps = [str(Path(a.maps_dir) / f"{m}.map") for m in a.maps.split(",") if m]
    ns = [int(x) for x in a.robots.split(",") if x]
    if a.bfs:
        bench_bfs(maps)
        return
    if a.profile:
        for mp in maps:
            for n in ns:
                profile(
                    {
                        "map": mp,
                        "robots": n,
                        "method": a.profile,
                        "category": a.category,
                        "seed": a.seed,
                        "planner": a.planner,
                    },
                    a.top,
                    a.cap,
                )
        return
    rows: list[dict] = []
    if a.from_csv:
        for f in a.from_csv.split(","):
            with open(f, newline="") as fh:
                rows.extend(_typed(r) for r in csv.DictReader(fh))
        names = list(dict.fromkeys(r["map"] for r in rows))
        maps = [str(Path(a.maps_dir) / f"{m}.map") for m in names]
        ns = sorted({r["robots"] for r in rows})
        a.methods = ",".join(dict.fromkeys(r["method"] for r in rows))
    fields = [
        "map",
        "robots",
        "method",
        "planner",
        "gc",
        "category",
        "seed",
        "status",
        "cpu_s",
        "peak_mb",
        "setup_cpu_s",
        "validate_cpu_s",
        "violations",
        "expanded",
        "soc",
        "makespan",
        "error",
    ]
    for mp in maps if not a.from_csv else ():
        for m in a.methods.split(","):
            stop = False
            for n in ns:
                spec = {
                    "map": mp,
                    "robots": n,
                    "method": m,
                    "category": a.category,
                    "seed": a.seed,
                    "planner": a.planner,
                    "gc": a.gc,
                }
                if stop:  # a smaller fleet already hit the cap: a larger one would too
                    rows.append({**spec, "map": Path(mp).stem, "status": "skipped"})
                    continue
                r = measure(spec, a.cap)
                rows.append(r)
                print(
                    f"{r['map']:24s} {m:8s} N={n:5d} {r['status']:12s} cpu {r.get('cpu_s')} s "
                    f"peak {r.get('peak_mb')} MB violations {r.get('violations', '-')} "
                    f"{r.get('error') or ''}",
                    flush=True,
                )
                stop = r["status"] == "timeout"
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    plot(rows, Path(a.plot))
    print(f"\nwrote {out} and {a.plot}")
    print("\n| map | method | " + " | ".join(f"N={n}" for n in ns) + " | exponent |")
    print("| --- | --- | " + " | ".join("---" for _ in ns) + " | --- |")
    for mp in maps:
        stem = Path(mp).stem
        for m in a.methods.split(","):
            sel = [r for r in rows if r["map"] == stem and r["method"] == m]
            cells = []
            for n in ns:
                r = next((r for r in sel if r["robots"] == n), None)
                if r is None:
                    cells.append("")
                elif r["status"] == "ok":
                    c = r["cpu_s"]  # (two digits below 1 s: 0.03 s does not print as 0.0)
                    cells.append(f"{c:.{2 if c < 1 else 1}f} s, {r['peak_mb']:.0f} MB")
                elif "LayoutError" in (r.get("error") or "") and "at most" in r["error"]:
                    cells.append("too many robots")  # the map holds fewer (the one-line error)
                elif "did not finish within" in (r.get("error") or ""):
                    # the run itself stopped at the simulator's step limit (not the CPU cap)
                    cells.append(f"step limit, {r['cpu_s']:.0f} s, {r['peak_mb']:.0f} MB")
                else:
                    cells.append(r["status"])
            k = fit_exponent(sel)
            print(
                f"| {stem} | {m} | " + " | ".join(cells) + f" | {'' if k is None else f'{k:.2f}'} |"
            )


if __name__ == "__main__":
    main()
