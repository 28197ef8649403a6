"""What lazy Adapt costs when claimed cells are real.

Runs VAH with its default lazy execution and with the strict reading (shortest
detours, strictly on-path verifiers: ``adapt_slack=0`` and the module without lazy
pricing), plus Naive Replan, on the same injections at each true fraction p, and
prints each one's summed D_m over Oracle (the reference when p > 0) per category.

    python benchmarks/bench_lazy_real.py [--robots 6,12] [--categories low,high,mixed]
        [--reps 5] [--fractions 0,0.25,0.5] [--seed 0]
"""

from __future__ import annotations

import argparse
from collections import defaultdict


def main() -> None:
    from vah.errors import ClaimError, OperatorError
    from vah.runner import RunConfig
    from vah.runner.run import _oracle_moves, add_excess, inject, run_method, scenario_for
    from vah.verification import DeterministicVerifier

    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--robots", default="6,12")
    ap.add_argument("--categories", default="low,high,mixed")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--fractions", default="0,0.25,0.5")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    tot: dict[tuple, int] = defaultdict(int)
    runs: dict[tuple, int] = defaultdict(int)
    fractions = [float(x) for x in a.fractions.split(",")]
    cats = a.categories.split(",")
    for p in fractions:
        for cat in cats:
            for n in (int(x) for x in a.robots.split(",")):
                for rep in range(a.reps):
                    cfg = RunConfig(
                        robots=n,
                        seed=a.seed + 1000 * rep + n,
                        category=cat,
                        method="vah",
                        true_fraction=p,
                    )
                    sc = scenario_for(cfg)
                    try:
                        inj = inject(sc, cfg)
                    except (ClaimError, OperatorError):
                        continue
                    res = {
                        "vah (lazy)": run_method(sc, cfg, inj),
                        "vah (strict)": run_method(
                            sc, cfg, inj, adapt_slack=0, verifier=DeterministicVerifier(lazy=False)
                        ),
                        "naive": run_method(sc, cfg.model_copy(update={"method": "naive"}), inj),
                    }
                    ref = _oracle_moves(sc, cfg, inj, list(res.values()))
                    for name, r in res.items():
                        add_excess(r, sc, inj, ref)
                        tot[(p, cat, name)] += r.metrics["excess"] or 0
                    runs[(p, cat)] += 1
    names = ("vah (lazy)", "vah (strict)", "naive")
    print(
        f"summed D_m (over Oracle when p > 0, else Nominal), N in {a.robots}, {a.reps} "
        "repetitions each"
    )
    print(f"  {'p':>5s} {'category':8s} {'runs':>4s} " + " ".join(f"{x:>13s}" for x in names))
    for p in fractions:
        for cat in cats:
            print(
                f"  {p:5.2f} {cat:8s} {runs[(p, cat)]:4d} "
                + " ".join(f"{tot[(p, cat, x)]:13d}" for x in names)
            )


if __name__ == "__main__":
    main()
