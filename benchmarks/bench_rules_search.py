"""How far can the paper's rules go? A search over valid initial assignments.

For every repetition of the containment grid, VAH is run with the default module and
with S perturbed copies of it: the initial call's record is shown to the module with
every price (each robot / stand-off excess, each Adapt cost) scaled by a random
factor in [1 - a, 1 + a] and shifted by a random 0..b moves (seeded per repetition
and sample). Each perturbed answer still goes through the answer validator against
the true record, so every run obeys the paper's rules; only which valid assignment
is chosen changes. The best realized D_m of the S + 1 runs per repetition is an
optimistic bound: a module that always picked, in hindsight, the best of those
assignments. Its CCR per condition is printed beside the default module's and the
paper's.

    python benchmarks/bench_rules_search.py [--samples 24] [--robots 3,6,9,12]
        [--categories low,high,mixed] [--reps 15] [--seed 0] [--layout NAME]
        [--workers 2] [--scale 0.6] [--shift 4]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import random
import time

from bench_containment import PAPER, repetition


class Perturbed:
    """The default module, shown prices perturbed on the initial call only."""

    def __init__(self, seed: int, scale: float, shift: int) -> None:
        from vah.verification import DeterministicVerifier

        self.inner = DeterministicVerifier()
        self.rng = random.Random(seed)
        self.scale, self.shift = scale, shift
        self.name = "deterministic-perturbed"

    def _p(self, x: int) -> int:
        return max(
            0,
            round(x * self.rng.uniform(1 - self.scale, 1 + self.scale))
            + self.rng.randint(0, self.shift),
        )

    def assign(self, record):
        if record.event != "initial":
            return self.inner.assign(record)
        robots = [
            r.model_copy(
                update={"adapt_cost": None if r.adapt_cost is None else self._p(r.adapt_cost)}
            )
            for r in record.robots
        ]
        sos = [
            s.model_copy(update={"excess": {k: self._p(v) for k, v in s.excess.items()}})
            for s in record.standoffs
        ]
        return self.inner.assign(record.model_copy(update={"robots": robots, "standoffs": sos}))


def _one(args: tuple) -> dict:
    n, cat, rep, seed0, layout, samples, scale, shift = args
    from vah.runner.run import add_excess, run_method
    from vah.trace import validate_trace

    sc, cfg, inj = repetition(n, cat, rep, seed0, layout)
    seed = cfg.seed
    naive = run_method(sc, cfg, inj)
    add_excess(naive, sc, inj)
    c = cfg.model_copy(update={"method": "vah"})
    got, bad = [], 0
    for k in range(samples + 1):
        kw = {} if k == 0 else {"verifier": Perturbed(seed * 1000 + k, scale, shift)}
        res = run_method(sc, c, inj, **kw)
        add_excess(res, sc, inj)
        tr = res.trace
        bad += bool(validate_trace(tr)) or any(not x["valid"] for x in tr.get("verifier_calls", []))
        got.append(res.metrics.get("excess") if res.status == "ok" else None)
    return {"key": (cat, n), "naive": naive.metrics["excess"], "excess": got, "bad": bad}


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--samples", type=int, default=24)
    ap.add_argument("--robots", default="3,6,9,12")
    ap.add_argument("--categories", default="low,high,mixed")
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--layout", default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scale", type=float, default=0.6)
    ap.add_argument("--shift", type=int, default=4)
    a = ap.parse_args()
    robots = [int(x) for x in a.robots.split(",")]
    cats = [x.strip() for x in a.categories.split(",")]
    jobs = [
        (n, c, r, a.seed, a.layout, a.samples, a.scale, a.shift)
        for c in cats
        for n in robots
        for r in range(a.reps)
    ]
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(a.workers) as pool:
        rows = pool.map(_one, jobs, chunksize=1)
    print(
        f"{len(jobs)} repetitions x {a.samples + 1} assignments in {time.perf_counter() - t0:.1f} "
        f"s wall (layout {a.layout or 'warehouse-48x28'}; scale {a.scale}, shift {a.shift}); runs "
        f"with a trace or answer violation: {sum(r['bad'] for r in rows)}"
    )
    print(
        f"  {'cond':10s} {'default':>8s} {'best-of':>8s} {'paper':>6s} {'default D_m':>12s} "
        f"{'best D_m':>9s} {'naive':>6s}"
    )
    means = {"default": [], "best": []}
    reach = {"default": 0, "best": 0}
    for c in cats:
        for n in robots:
            rs = [r for r in rows if r["key"] == (c, n)]
            dn = sum(r["naive"] for r in rs)
            d0 = sum(r["excess"][0] for r in rs)
            db = sum(min(x for x in r["excess"] if x is not None) for r in rs)
            c0, cb = 1 - d0 / dn, 1 - db / dn
            means["default"].append(c0)
            means["best"].append(cb)
            p = PAPER[(c, n)]
            reach["default"] += c0 >= p - 1e-9
            reach["best"] += cb >= p - 1e-9
            print(f"  {c:6s}{n:>4d} {c0:8.2f} {cb:8.2f} {p:6.2f} {d0:12d} {db:9d} {dn:6d}")
    for k in ("default", "best"):
        v = means[k]
        print(
            f"{k}: mean CCR {sum(v) / len(v):.3f}, min {min(v):.2f}, >= paper in "
            f"{reach[k]}/{len(v)}"
        )


if __name__ == "__main__":
    main()
