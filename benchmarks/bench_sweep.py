"""Benchmark: the paper preset (4 x 4 conditions, 15 repetitions, every registered method of the
paper's six, deterministic modules) with ``--workers 2`` in a temporary directory.

Prints the wall time (whole command, sweep + report) and the peak memory of the process tree:
- ``tree peak RSS``: the largest sum of RSS over the `vah` process and all its descendants,
  sampled every 50 ms with psutil (the figure to compare with the 1 GB budget);
- ``largest single process``: ``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss``, the max RSS of
  the largest waited-for descendant (exact, but not a sum).
Also the CPU time of the tree (psutil user + sys of every process in it, last sample) and the
load average: when other work shares the machine, CPU time / workers is what an idle machine needs.
Target (issue 7): <= 120 s and <= 1 GB on the 2-core machine.

    .venv/bin/python benchmarks/bench_sweep.py [--workers 2] [--keep DIR] \\
        [extra vah experiment args]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


def _tree_sample(pid: int, cpu: dict[int, float]) -> int:
    """The summed RSS of the tree now; updates ``cpu`` (pid -> user+sys seconds last seen)."""
    import psutil

    try:
        p = psutil.Process(pid)
        procs = [p, *p.children(recursive=True)]
    except psutil.Error:
        return 0
    total = 0
    for q in procs:
        with contextlib.suppress(psutil.Error):  # a worker that just exited
            total += q.memory_info().rss
            t = q.cpu_times()
            cpu[q.pid] = t.user + t.system
    return total


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--keep", type=Path, default=None, help="Write the results here instead of a temp dir."
    )
    args, extra = ap.parse_known_args()
    vah = Path(sys.executable).with_name("vah")
    tmp = Path(tempfile.mkdtemp(prefix="vah-bench-"))
    out = args.keep or tmp / "paper"
    if out.exists():
        shutil.rmtree(out)
    cmd = [
        str(vah),
        "experiment",
        "--preset",
        "paper",
        "--workers",
        str(args.workers),
        "--out",
        str(out),
        "--no-progress",
        *extra,
    ]
    print("$", " ".join(cmd), flush=True)
    load0 = os.getloadavg()[0]
    peak = 0
    cpu_seen: dict[int, float] = {}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)
    stop = threading.Event()

    def sample() -> None:
        nonlocal peak
        while not stop.is_set():
            peak = max(peak, _tree_sample(proc.pid, cpu_seen))
            stop.wait(0.05)

    try:
        import psutil  # noqa: F401

        th = threading.Thread(target=sample, daemon=True)
        th.start()
    except ImportError:
        th = None
    rc = proc.wait()
    wall = time.perf_counter() - t0
    stop.set()
    if th is not None:
        th.join()
    child_max_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB on Linux
    cpu = sum(cpu_seen.values())  # sampled: may miss the last 50 ms of each process
    print(f"exit code: {rc}")
    print(f"wall time: {wall:.1f} s (target <= 120 s)")
    if th is not None:
        print(f"tree peak RSS (psutil, sampled 50 ms): {peak / 2**20:.0f} MiB (target <= 1024 MiB)")
    print(f"largest single process (getrusage children maxrss): {child_max_kib / 1024:.0f} MiB")
    # the machine may be shared: CPU time / workers is the wall time an idle machine would need
    if th is not None:
        print(
            f"CPU time of the process tree (psutil user+sys): {cpu:.1f} s = "
            f"{cpu / args.workers:.1f} s per worker"
        )
    print(
        f"load average (1 min) before / after: {load0:.2f} / {os.getloadavg()[0]:.2f} on "
        f"{os.cpu_count()} CPUs"
    )
    if args.keep is None:
        shutil.rmtree(tmp, ignore_errors=True)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
