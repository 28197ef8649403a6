"""Local replans for large fleets (RunConfig.replans; docs/semantics.md, "Planner for
large fleets"): one VAH run under ``all`` (the paper's E0) and under ``local``, each in
its own process, printing CPU seconds, D_m, SOC, planner calls and V calls.

    python benchmarks/bench_replans.py [--layout MAP] [--robots 100] [--category mixed]
        [--seeds 0,1,2]

CPU seconds are of a shared machine: noisy (repeat and compare medians).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_MAP = HERE.parent.parent / "shared" / "maps" / "warehouse-10-20-10-2-1.map"


def child(spec: dict) -> dict:
    import time

    from vah import api

    cfg = api.RunConfig(
        robots=spec["robots"],
        layout=spec["layout"],
        category=spec["category"],
        seed=spec["seed"],
        method="vah",
        replans=spec["replans"],
    )
    t0 = time.process_time()
    res = api.run(cfg)
    cpu = time.process_time() - t0
    c = res.trace["counters"]
    return {
        "cpu_s": round(cpu, 2),
        "status": res.status,
        "excess": res.metrics.get("excess"),
        "soc": res.metrics.get("soc"),
        "plan_calls": c.get("plan_calls"),
        "verifier_calls": c.get("verifier_calls"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", default=str(DEFAULT_MAP))
    ap.add_argument("--robots", type=int, default=100)
    ap.add_argument("--category", default="mixed")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        print(json.dumps(child(json.loads(a.child))))
        return
    print(f"# VAH, {a.robots} robots, {Path(a.layout).stem}, {a.category}")
    print("| seed | replans | CPU s | D_m | SOC | plan calls | V calls | status |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for seed in (int(s) for s in a.seeds.split(",")):
        for mode in ("all", "local"):
            spec = {
                "robots": a.robots,
                "layout": a.layout,
                "category": a.category,
                "seed": seed,
                "replans": mode,
            }
            out = subprocess.run(
                [sys.executable, __file__, "--child", json.dumps(spec)],
                capture_output=True,
                text=True,
                check=True,
            )
            r = json.loads(out.stdout.strip().splitlines()[-1])
            print(
                f"| {seed} | {mode} | {r['cpu_s']} | {r['excess']} | {r['soc']} | "
                f"{r['plan_calls']} | {r['verifier_calls']} | {r['status']} |"
            )


if __name__ == "__main__":
    main()
