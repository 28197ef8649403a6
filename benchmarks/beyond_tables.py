"""The README's study tables ("Beyond the paper: the study") from one results directory.

    python benchmarks/beyond_tables.py results/beyond

reads DIR/results.sqlite (a `vah experiment` sweep with the axes --true-fraction and
--claims, and `--attack K,...` results when there are) and prints, as Markdown:

1. per p (one claim): each method's mean D_m (over Oracle where p > 0, over Nominal at
   p = 0), makespan, coverage, robots that stood next to a real obstacle, over every
   condition's finished runs;
2. per condition: vah-plus's CCR at p = 0, and D_m of Naive, VAH and vah-plus at every
   p > 0 (the issue's done-when);
3. repeated claims: the same metrics at every K > 1 run;
4. vah-plus against Naive and VAH repetition by repetition (lower / equal / higher D_m),
   and when the claim is resolved (T_V - t_H, SOC(T_V) - SOC);
5. worst-case claims: each method's worst-case D_m per k at the attacked N, beside its
   mean D_m at that N (p = 0, one claim).

Means are over finished runs (n given); D_m means over the runs where the method finished.
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict
from pathlib import Path

from vah.experiments import ResultsStore
from vah.metrics import ccr as ccr_of
from vah.report.tables import display, row_setting

ORDER = ("nominal", "oracle", "naive", "verify-min", "verify-all", "rule-vah", "vah", "vah-plus")
CATS = ("low", "high", "mixed")


def _name(m: str) -> str:
    return {"vah": "VAH", "vah-plus": "vah-plus", "oracle": "Oracle", "nominal": "Nominal"}.get(
        m, display(m)
    )


def _mean(xs: list[float]) -> float | None:
    return math.fsum(xs) / len(xs) if xs else None


def _f(v: float | None, d: int = 1) -> str:
    return "—" if v is None else f"{v:.{d}f}"


def _val(r: dict, key: str) -> float | None:
    if r["status"] != "ok":
        return None
    v = r.get(key) if r.get(key) is not None else (r.get("metrics") or {}).get(key)
    if v is None and key == "near_real" and not r.get("true_fraction"):
        v = 0
    return None if v is None else float(v)


def _md(header: list[str], rows: list[list[str]]) -> str:
    out = [
        "| " + " | ".join(header) + " |",
        "| " + " | ".join(["---"] + [":---:"] * (len(header) - 1)) + " |",
    ]
    return "\n".join(out + ["| " + " | ".join(r) + " |" for r in rows])


def metric_table(runs: list[dict], methods: list[str]) -> str:
    rows = []
    for m in methods:
        mine = [r for r in runs if r["method"] == m]
        fin = [r for r in mine if r["status"] == "ok"]
        cells = [
            _f(_mean([v for r in fin if (v := _val(r, k)) is not None]), d)
            for k, d in (("excess", 2), ("makespan", 1), ("coverage", 3), ("near_real", 2))
        ]
        rows.append([_name(m), *cells, f"{len(fin)}/{len(mine)}"])
    return _md(["method", "D_m", "makespan", "coverage", "robots next to real", "finished"], rows)


def condition_table(by_set: dict, methods: list[str]) -> str:
    ps = sorted(p for (p, k, _t) in by_set if k == 1 and p > 0)
    cols = [m for m in ("naive", "vah", "vah-plus") if m in methods]
    header = ["condition", "CCR vah-plus p = 0"] + [
        f"D_m {_name(m)} p = {p:g}" for p in ps for m in cols
    ]
    rows = []
    sums: dict[tuple[float, str], list[float]] = defaultdict(list)
    p0 = by_set.get((0.0, 1, 0), [])
    present = {(r["category"], int(r["robots"])) for s in by_set.values() for r in s}
    for cat in CATS:
        for n in sorted(n for c, n in present if c == cat):

            def pick(rs, m, cat=cat, n=n):
                return {
                    r["rep"]: r.get("excess")
                    for r in rs
                    if r["category"] == cat and int(r["robots"]) == n and r["method"] == m
                }

            plus, naive = pick(p0, "vah-plus"), pick(p0, "naive")
            reps = sorted(set(plus) & set(naive))
            c = ccr_of([plus[k] for k in reps], [naive[k] for k in reps]) if reps else None
            row = [f"{cat} {n}", _f(c, 2)]
            for p in ps:
                for m in cols:
                    xs = [v for v in pick(by_set[(p, 1, 0)], m).values() if v is not None]
                    sums[(p, m)] += xs
                    row.append(_f(_mean(xs)))
            rows.append(row)
    rows.append(["grid mean", ""] + [_f(_mean(sums[(p, m)]), 2) for p in ps for m in cols])
    return _md(header, rows)


def paired_md(by_set: dict, methods: list[str], mine: str = "vah-plus") -> str:
    """Per setting, repetition by repetition: how often ``mine`` has a lower / equal / higher D_m
    than each other method, and when the claim is resolved (T_V - t_H, SOC(T_V) - SOC)."""
    others = [m for m in ("naive", "vah") if m in methods]
    rows = []
    for s, rs in sorted(by_set.items()):
        reps: dict[tuple, dict[str, dict]] = defaultdict(dict)
        for r in rs:
            if r["status"] == "ok":
                reps[(r["category"], r["robots"], r["rep"])][r["method"]] = r
        row = [f"p = {s[0]:g}, K = {s[1]}"]
        for m in others:
            pairs = [
                (d[mine]["excess"], d[m]["excess"]) for d in reps.values() if mine in d and m in d
            ]
            row.append(
                f"{sum(a < b for a, b in pairs)} / {sum(a == b for a, b in pairs)} / "
                f"{sum(a > b for a, b in pairs)}"
            )
        for m in (mine, "vah"):
            fin = [d[m] for d in reps.values() if m in d and d[m].get("T_V") is not None]
            row.append(
                _f(_mean([r["T_V"] - r["t_H"] for r in fin]))
                + " / "
                + _f(_mean([r["soc_tv"] - r["soc"] for r in fin]))
            )
        rows.append(row)
    return _md(
        [
            "setting",
            *[f"{mine} vs {_name(m)}: lower / equal / higher D_m" for m in others],
            f"{mine}: T_V - t_H / SOC(T_V) - SOC",
            "VAH: T_V - t_H / SOC(T_V) - SOC",
        ],
        rows,
    )


def attack_md(attack: dict, runs: list[dict], methods: list[str]) -> str:
    rows_by = {
        (r["robots"], r.get("cells", attack.get("cells")), r["method"]): r for r in attack["rows"]
    }
    ns = sorted({n for n, _, _ in rows_by})
    ks = sorted({k for _, k, _ in rows_by})
    out = []
    for n in ns:
        rows = []
        for m in methods:
            if not any((n, k, m) in rows_by for k in ks):
                continue
            ex = [
                r["excess"]
                for r in runs
                if int(r["robots"]) == n
                and r["method"] == m
                and r["status"] == "ok"
                and r.get("excess") is not None
                and row_setting(r) == (0.0, 1, 0)
            ]
            cells = []
            for k in ks:
                r = rows_by.get((n, k, m))
                cells.append(
                    "—"
                    if r is None
                    else (str(r["worst_excess"]) if r["status"] == "ok" else f"{r['status']}")
                )
            rows.append([_name(m), _f(_mean(ex)), *cells])
        out.append(
            f"N = {n}, budget {attack['budget']} simulations per (method, k), "
            f"seed {attack['seed']}:\n\n"
            + _md(
                ["method", "mean D_m (random claims)", *[f"worst D_m, k = {k}" for k in ks]], rows
            )
        )
    return "\n\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("directory", type=Path)
    a = ap.parse_args(argv)
    with ResultsStore(a.directory) as st:
        runs = st.runs()
        attack = st.meta_json("attack")
    methods = [m for m in ORDER if any(r["method"] == m for r in runs)]
    methods += sorted({r["method"] for r in runs} - set(methods))
    by_set: dict[tuple, list[dict]] = defaultdict(list)
    for r in runs:
        by_set[row_setting(r)].append(r)
    for (p, k, _t), rs in sorted(by_set.items()):
        if k != 1:
            continue
        ref = "Oracle" if p > 0 else "Nominal"
        n_cond = len({(r["category"], r["robots"]) for r in rs})
        print(f"### p = {p:g} (one claim; D_m over {ref}; {n_cond} conditions)\n")
        print(metric_table(rs, methods) + "\n")
    if any(p > 0 for (p, k, _t) in by_set if k == 1):
        print("### Per condition\n")
        print(condition_table(by_set, methods) + "\n")
    if "vah-plus" in methods:
        print("### vah-plus repetition by repetition\n")
        print(paired_md(by_set, methods) + "\n")
    for (p, k, t), rs in sorted(by_set.items()):
        if k == 1:
            continue
        print(
            f"### K = {k} claims, T = {t} steps apart "
            f"(p = {p:g}; D_m over {'Oracle' if p > 0 else 'Nominal'})\n"
        )
        print(metric_table(rs, methods) + "\n")
    if attack and attack.get("rows"):
        print("### Worst-case claims\n")
        print(attack_md(attack, runs, methods) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
