"""vah-plus against VAH and Naive Replan (issue 15 part 5): reads sweep folders, prints the figures.

    vah experiment --robots 3,6,9,12 --categories low,high,mixed --reps 15 --seed 0 --workers 2 \\
        -m naive,vah,vah-plus [--true-fraction P] --out results/plus-pP
    python benchmarks/bench_plus.py results/plus-p0 results/plus-p0.25 results/plus-p0.5

For each folder (one p, read from its config.toml): CCR per condition (ccr.csv), the mean
excess D_m per condition and method (runs.csv; against Nominal at p = 0, Oracle at p > 0),
and the grid average over the repetitions where every method finished. Markdown tables.
"""

from __future__ import annotations

import csv
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

CATS = ("low", "high", "mixed", "kill")


def _p(folder: Path) -> float:
    cfg = tomllib.loads((folder / "config.toml").read_text())
    cfg = cfg.get("experiment", cfg)
    p = cfg.get("true_fraction", 0.0)
    if isinstance(p, list):  # a sweep axis since the axes landed: one value per folder here
        if len(p) != 1:
            sys.exit(f"{folder}: one true fraction per folder, got {p}")
        p = p[0]
    return float(p)


def table(folder: Path) -> str:
    p = _p(folder)
    runs = list(csv.DictReader((folder / "runs.csv").open()))
    methods = list(dict.fromkeys(r["method"] for r in runs))
    by: dict[tuple, dict[str, float]] = defaultdict(dict)
    for r in runs:
        if r["status"] == "ok" and r["excess"] != "":
            by[(r["category"], int(r["N"]), int(r["rep"]))][r["method"]] = float(r["excess"])
    full = {k: v for k, v in by.items() if all(m in v for m in methods)}
    ccr: dict[tuple, str] = {}
    for r in csv.DictReader((folder / "ccr.csv").open()):
        ccr[(r["category"], int(r["N"]), r["method"])] = (
            f"{float(r['ccr']):.2f}" if r["ccr"] else "-"
        )
    conds = sorted({(c, n) for c, n, _ in full}, key=lambda cn: (CATS.index(cn[0]), cn[1]))
    ccr_m = [m for m in methods if m != "naive"]
    head = ["condition", *[f"CCR {m}" for m in ccr_m], *[f"D_m {m}" for m in methods], "reps"]
    out = [
        f"p = {p:g} (D_m against {'Oracle' if p > 0 else 'Nominal'}; `{folder}`)",
        "",
        "| " + " | ".join(head) + " |",
        "| " + " | ".join(["---"] + [":---:"] * (len(head) - 1)) + " |",
    ]
    allx: dict[str, list[float]] = defaultdict(list)
    for c, n in conds:
        reps = [v for (cc, nn, _), v in full.items() if (cc, nn) == (c, n)]
        row = [f"{c} {n}", *[ccr.get((c, n, m), "-") for m in ccr_m]]
        for m in methods:
            xs = [v[m] for v in reps]
            allx[m].extend(xs)
            row.append(f"{sum(xs) / len(xs):.1f}")
        row.append(str(len(reps)))
        out.append("| " + " | ".join(row) + " |")
    mins = [
        min(
            (float(ccr[(c, n, m)]) for c, n in conds if ccr.get((c, n, m), "-") != "-"),
            default=float("nan"),
        )
        for m in ccr_m
    ]
    out.append(
        "| grid | "
        + " | ".join(f"min {x:.2f}" for x in mins)
        + " | "
        + " | ".join(f"{sum(allx[m]) / len(allx[m]):.2f}" for m in methods)
        + f" | {len(full)} |"
    )
    # the grid's other costs, over the same repetitions
    keys = set(full)
    rows = [r for r in runs if (r["category"], int(r["N"]), int(r["rep"])) in keys]
    out += [
        "",
        "| method | makespan | T_V - t_H | runs with T_V | SOC(T_V) - SOC | coverage |",
        "| --- | :---: | :---: | :---: | :---: | :---: |",
    ]
    for m in methods:
        rs = [r for r in rows if r["method"] == m]
        tv = [float(r["T_V"]) - float(r["t_H"]) for r in rs if r["T_V"] != ""]
        mean = lambda xs: sum(xs) / len(xs) if xs else float("nan")  # noqa: E731
        out.append(
            f"| {m} | {mean([float(r['makespan']) for r in rs]):.1f} | {mean(tv):.1f} | "
            f"{len(tv)}/{len(rs)} | "
            f"{mean([float(r['soc_tv']) - float(r['soc']) for r in rs]):.1f} | "
            f"{100 * mean([float(r['coverage']) for r in rs]):.1f} % |"
        )
    return "\n".join(out)


def main(argv: list[str]) -> None:
    if not argv:
        sys.exit(__doc__)
    for a in argv:
        print(table(Path(a)))
        print()


if __name__ == "__main__":
    main(sys.argv[1:])
