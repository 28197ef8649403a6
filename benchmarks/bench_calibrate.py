"""The machine's speed at this moment: CPU seconds of 20 million Python additions.

CPU-second figures in the README and docs/scale-log.md are quoted beside this loop's
reading, taken just before and after them: the shared machines they were measured on
drift within minutes, and one session ran on a machine about three times faster than
another (the loop read 3.4-6.2 s on the first, 1.1-1.4 s on the second). Compare two
figures only when their readings agree, or compare interleaved runs
(`bench_command.py --vs`).

    python benchmarks/bench_calibrate.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

# at module level, with global names, as the loop was first run (a function's locals
# run it about twice as fast, and the earlier readings would not compare)
LOOP = "s = 0\nfor i in range(n):\n    s += i\n"


def loop(n: int = 20_000_000) -> float:
    """CPU seconds of ``n`` additions in a plain Python loop run as module code."""
    code = compile(LOOP, "<calibration>", "exec")
    t = time.process_time()
    exec(code, {"n": n})
    return time.process_time() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="readings to take")
    a = ap.parse_args()
    got = [loop() for _ in range(max(1, a.repeat))]
    print(
        "calibration loop (20M Python additions): " + ", ".join(f"{s:.2f}" for s in got) + " CPU s"
    )


if __name__ == "__main__":
    main()
