"""How long `vah layout show` takes on open N x N maps up to the map-cell limit (issue 13),
and how fast a map over the limit is refused.

    .venv/bin/python benchmarks/bench_limits.py [--sizes 256,512,1024] [--reps 3]

Prints, per size, the wall time of load_layout (parse, grid, generated stations) plus the
text rendering, min and median over the repetitions, and the peak RSS of the process.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import tempfile
import time
from pathlib import Path

from vah import api
from vah.errors import LayoutError
from vah.files import limit


def open_map(n: int) -> str:
    # shelves every 5th column, aisles every 4th row: many open cells for stations
    rows = [
        "".join("@" if (x % 5 == 2 and y % 4 != 0) else "." for x in range(n)) for y in range(n)
    ]
    return f"type octile\nheight {n}\nwidth {n}\nmap\n" + "\n".join(rows) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="256,512,1024")
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    print(f"map-cell limit: {limit('map_cells'):,} (VAH_MAX_MAP_CELLS)")
    with tempfile.TemporaryDirectory() as d:
        for n in [int(s) for s in args.sizes.split(",")] + [1500]:
            p = Path(d) / f"open{n}.map"
            p.write_text(open_map(n))
            times, refused = [], None
            for _ in range(args.reps):
                t0 = time.perf_counter()
                try:
                    api.layout_text(api.load_layout(p, robots=12))
                except LayoutError as err:
                    refused = str(err)
                times.append(time.perf_counter() - t0)
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            what = "refused" if refused else "shown"
            print(
                f"{n:>5} x {n:<5} {n * n:>10,} cells  {what:7}  min {min(times):7.3f} s  "
                f"median {statistics.median(times):7.3f} s  peak RSS so far {rss:,.0f} MB"
            )


if __name__ == "__main__":
    main()
