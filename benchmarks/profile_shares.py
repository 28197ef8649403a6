"""Inclusive and self shares of a py-spy raw profile, per function.

    py-spy record -r 50 -f raw -o run.txt -- python -m vah run \\
        --layout ../shared/maps/warehouse-20-40-10-2-1.map -n 1000 -c mixed -m vah
    python benchmarks/profile_shares.py run.txt [--top 30] [--only vah]

Each line of py-spy's raw format is a stack (frames joined by ';') and its sample
count. A function's inclusive share counts every sample whose stack contains it once;
its self share, the samples where it is the innermost frame. ``--only vah`` keeps the
functions of the package ``vah`` (files named ``vah/...``).
"""

from __future__ import annotations

import argparse
import re
from collections import Counter

_FRAME = re.compile(r"^(?P<fn>.*?) \((?P<file>[^:)]*)(?::\d+)?\)$")


def frame_name(frame: str) -> str:
    """'Fleet.plan (/x/src/vah/methods/base.py:512)' -> 'Fleet.plan vah/methods/base.py'."""
    m = _FRAME.match(frame.strip())
    if m is None:
        return frame.strip()
    path = m["file"]
    for root in ("site-packages/", "/src/"):  # py-spy names files by import path or in full
        if root in path:
            path = path.split(root, 1)[1]
    return f"{m['fn']} {path}"


def shares(lines) -> tuple[int, Counter, Counter]:
    inclusive: Counter = Counter()
    own: Counter = Counter()
    total = 0
    for line in lines:
        line = line.rstrip()
        if not line:
            continue
        stack, _, n = line.rpartition(" ")
        count = int(n)
        total += count
        frames = [frame_name(f) for f in stack.split(";")]
        for f in set(frames):
            inclusive[f] += count
        own[frames[-1]] += count
    return total, inclusive, own


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("profile", help="py-spy record -f raw output")
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--only", default=None, help="keep functions whose file is under this")
    ns = ap.parse_args()
    with open(ns.profile) as f:
        total, inclusive, own = shares(f)
    keep = (lambda k: f" {ns.only}/" in k) if ns.only else (lambda k: True)  # 'fn path'
    print(f"{total} samples")
    print("| function | inclusive | self |")
    print("| --- | --- | --- |")
    rows = [(k, v) for k, v in inclusive.most_common() if keep(k)][: ns.top]
    for k, v in rows:
        print(f"| `{k}` | {100 * v / total:.1f} % | {100 * own[k] / total:.1f} % |")


if __name__ == "__main__":
    main()
