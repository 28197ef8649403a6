"""Print the README's paper-comparison tables from finished sweeps (their ccr.csv and
coverage.csv), next to the paper's figures.

    python benchmarks/readme_tables.py results/paper [results/paper-wide]

With two folders it also prints the layout-sensitivity table (every method's CCR and
coverage at N = 12 on both layouts).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

#: The paper's Table "Cascade containment ratio": Verify-Min / Verify-All / Rule-based VAH / Ours.
PAPER = {
    ("low", 3): (-3.89, -5.14, -4.06, 1.00),
    ("low", 6): (-1.31, -5.32, -1.89, 1.00),
    ("low", 9): (-1.36, -17.18, -2.22, 0.98),
    ("low", 12): (-1.16, -6.56, -2.37, 0.96),
    ("high", 3): (-5.49, -8.90, -5.47, -0.65),
    ("high", 6): (-1.25, -2.41, -1.51, 0.81),
    ("high", 9): (-0.50, -0.91, -0.67, 0.89),
    ("high", 12): (-0.05, -0.47, -0.17, 0.83),
    ("mixed", 3): (-16.60, -22.10, -16.63, 0.60),
    ("mixed", 6): (-4.12, -5.94, -4.18, 0.83),
    ("mixed", 9): (-3.22, -5.01, -3.35, 0.86),
    ("mixed", 12): (-3.87, -5.42, -4.26, 0.95),
}
METHODS = ("verify-min", "verify-all", "rule-vah", "vah")
CATS = ("low", "high", "mixed")


def _num(r: dict, k: str) -> float | None:
    v = r.get(k, "")
    return float(v) if v not in ("", None) else None


def _read(
    path: Path, col: str
) -> dict[tuple[str, int, str], tuple[float | None, float | None, float | None]]:
    out = {}
    with path.open() as f:
        for r in csv.DictReader(f):
            out[(r["category"], int(r["N"]), r["method"])] = (
                _num(r, col),
                _num(r, "ci_low"),
                _num(r, "ci_high"),
            )
    return out


def _f(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def ccr_table(d: Path) -> None:
    ccr = _read(d / "ccr.csv", "ccr")
    print(
        "| Scenario | N | Verify-Min | Verify-All | Rule-based VAH | VAH (95 % CI) | paper: VMin "
        "/ VAll / Rule / Ours |"
    )
    print("| --- | --- | :---: | :---: | :---: | :---: | :---: |")
    vals, reach, worst, short = [], 0, 1e9, []
    for c in CATS:
        for i, n in enumerate((3, 6, 9, 12)):
            row = [ccr.get((c, n, m), (None, None, None)) for m in METHODS]
            v = row[3]
            p = PAPER[(c, n)]
            cell = f"**{_f(v[0])}** [{_f(v[1])}, {_f(v[2])}]" if v[0] is not None else "-"
            print(
                f"| {c.capitalize() if i == 0 else ''} | {n} | {_f(row[0][0])} | {_f(row[1][0])} "
                f"| {_f(row[2][0])} | {cell} | {' / '.join(f'{x:.2f}' for x in p)} |"
            )
            if v[0] is not None:
                vals.append(v[0])
                reach += v[0] >= p[3] - 1e-9
                if v[0] < p[3] - 1e-9:
                    short.append(f"{c.capitalize()} {n} ({v[0]:.2f} vs {p[3]:.2f})")
                worst = min(worst, v[0])
    if vals:
        print(
            f"\nVAH: mean CCR {sum(vals) / len(vals):.2f} over the {len(vals)} conditions (paper "
            f"0.76), at least the paper's value in {reach} of 12, lowest {worst:.2f}. Short of "
            f"the paper: {', '.join(short) or 'none'}."
        )


def _cov(t: dict, key: tuple) -> str:
    v = t.get(key, (None,))[0]
    return "-" if v is None else (f"{100 * v:.1f} %" if abs(v - 1) > 1e-9 else "100 %")


def layout_table(a: Path, b: Path) -> None:
    ca, cb = _read(a / "ccr.csv", "ccr"), _read(b / "ccr.csv", "ccr")
    va, vb = _read(a / "coverage.csv", "coverage"), _read(b / "coverage.csv", "coverage")
    methods = ("naive", *METHODS)
    print(
        f"\n| N = 12 | method | CCR {a.name} | CCR {b.name} | coverage {a.name} | coverage "
        f"{b.name} |"
    )
    print("| --- | --- | :---: | :---: | :---: | :---: |")
    for c in (*CATS, "kill"):
        for k, m in enumerate(methods):
            key = (c, 12, m)
            print(
                f"| {c.capitalize() if k == 0 else ''} | {m} | "
                f"{_f(ca.get(key, (None,))[0]) if m != 'naive' else '-'} | "
                f"{_f(cb.get(key, (None,))[0]) if m != 'naive' else '-'} | {_cov(va, key)} | "
                f"{_cov(vb, key)} |"
            )
    for name, t in ((a.name, ca), (b.name, cb)):
        vals = [
            t[(c, n, "vah")][0]
            for c in CATS
            for n in (3, 6, 9, 12)
            if t.get((c, n, "vah"), (None,))[0] is not None
        ]
        if vals:
            print(
                f"\nVAH on {name}: mean CCR {sum(vals) / len(vals):.2f}, lowest {min(vals):.2f} "
                f"(Low, High, Mixed; N = 3..12)."
            )


def facts(d: Path) -> None:
    """The README's sentences under the CCR table: coverage at N = 12, and where VAH's
    SOC and makespan stand against the other methods (summary.csv)."""
    cov = _read(d / "coverage.csv", "coverage")
    parts = []
    for c in (*CATS, "kill"):
        each = ", ".join(f"{m} {_cov(cov, (c, 12, m))}" for m in ("naive", *METHODS))
        parts.append(f"{c.capitalize()}: {each}")
    print("\nCoverage at N = 12 -- " + "; ".join(parts) + ".")
    rows: dict[tuple[str, int, str], dict] = {}
    with (d / "summary.csv").open() as f:
        for r in csv.DictReader(f):
            rows[(r["category"], int(r["N"]), r["method"])] = r
    conds = [(c, n) for c in (*CATS, "kill") for n in (3, 6, 9, 12)]
    lowest = 0
    for c, n in conds:
        soc = {m: _num(rows[(c, n, m)], "soc_mean") for m in METHODS if (c, n, m) in rows}
        soc = {m: v for m, v in soc.items() if v is not None}
        lowest += bool(soc) and min(soc, key=soc.get) == "vah"
    print(
        f"VAH has the lowest mean SOC of the verifying methods in {lowest} of {len(conds)} "
        "conditions."
    )
    gaps, base = [], []
    for c in CATS:
        for n in (3, 6, 9, 12):
            nv = _num(rows[(c, n, "naive")], "makespan_mean")
            gaps.append(nv - _num(rows[(c, n, "vah")], "makespan_mean"))
            base += [_num(rows[(c, n, m)], "makespan_mean") - nv for m in METHODS[:3]]
    shorter = [g for g in gaps if g > 0]
    print(
        f"VAH's mean makespan is shorter than Naive Replan's in {len(shorter)} of {len(gaps)} "
        f"Low/High/Mixed conditions ({min(gaps):.1f} to {max(gaps):.1f} steps shorter); the "
        f"three baselines are {min(base):.1f} to {max(base):.1f} steps longer than Naive Replan."
    )


def main() -> None:
    dirs = [Path(x) for x in sys.argv[1:]]
    if not dirs:
        sys.exit(__doc__)
    ccr_table(dirs[0])
    facts(dirs[0])
    if len(dirs) > 1:
        layout_table(dirs[0], dirs[1])


if __name__ == "__main__":
    main()
