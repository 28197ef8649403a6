"""CPU time of a whole `vah` command, as a user runs it (issue 12's goals name two).

Each run is its own process (``python -m vah ARGS``, output discarded); its CPU time
(user + sys) and peak resident memory come from the operating system's accounting of
the finished child. One warm-up run is not counted (it writes the bytecode caches).
With ``--vs SRC`` the command also runs on the source tree ``SRC`` (put first on
``PYTHONPATH``), the two alternating A B B A ..., and the ratio of medians is printed.
With ``--together`` each pair is started at once, one process a core (2 cores), and
every pair's ratio is printed: on a machine whose speed drifts within minutes, runs
one after the other did not compare (issue 12, stop 22). With ``--pin`` as well, the
two processes of a pair are pinned one to each core, swapped from pair to pair, and
the geometric mean of the ratios is printed: on this machine one core ran the same
command in 187 CPU s and the other in 116 s (stop 23), so an unpinned pair's ratio
depended on where the scheduler put each process. Give an even ``-n``.

    python benchmarks/bench_command.py -n 5 -- run \\
        --layout ../shared/maps/warehouse-10-20-10-2-1.map -n 100 -c mixed -m vah
    python benchmarks/bench_command.py -n 7 --vs /tmp/old -- run -n 12 -c mixed -m vah
    python benchmarks/bench_command.py -n 3 --vs /tmp/old --together -- run \
        --layout ../shared/maps/warehouse-20-40-10-2-1.map -n 1000 -c mixed -m vah
    python benchmarks/bench_command.py -n 2 --vs /tmp/old --together --pin -- run \
        --layout ../shared/maps/warehouse-20-40-10-2-1.map -n 1000 -c mixed -m vah

Shared machines are noisy: quote medians, and compare only interleaved runs.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"


def once(src: Path, args: list[str]) -> tuple[float, float]:
    """(CPU seconds, peak RSS in MB) of one ``python -m vah ARGS`` on ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src))
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # as a user's shell: bytecode cached
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(
        [sys.executable, "-m", "vah", *args], env=env, stdout=subprocess.DEVNULL, check=True
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, after.ru_maxrss / 1024  # ru_maxrss: the largest child so far, in KiB


def together(
    srcs: list[Path], args: list[str], cpus: list[int] | None = None
) -> list[tuple[float, float]]:
    """(CPU seconds, peak RSS in MB) of ``python -m vah ARGS`` on each of ``srcs``, all
    started at once (each child's own accounting, from ``wait4``); with ``cpus`` the
    k-th is pinned to core ``cpus[k]``."""
    procs = []
    for k, src in enumerate(srcs):
        env = dict(os.environ, PYTHONPATH=str(src))
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        pin = None
        if cpus is not None:

            def pin(core: int = cpus[k]) -> None:  # in the child, before the exec
                os.sched_setaffinity(0, {core})

        procs.append(
            subprocess.Popen(
                [sys.executable, "-m", "vah", *args],
                env=env,
                stdout=subprocess.DEVNULL,
                preexec_fn=pin,
            )
        )
    out: dict[int, tuple[float, float]] = {}
    while len(out) < len(procs):
        pid, status, ru = os.wait4(-1, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            raise SystemExit(f"a run failed (exit {os.waitstatus_to_exitcode(status)})")
        out[pid] = (ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024)
    return [out[p.pid] for p in procs]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", "--runs", type=int, default=5, help="counted runs of each tree")
    ap.add_argument("--vs", type=Path, default=None, help="a second source tree (its src/)")
    ap.add_argument(
        "--together",
        action="store_true",
        help="with --vs: start each pair at once, print each ratio",
    )
    ap.add_argument(
        "--pin",
        action="store_true",
        help="with --together: one process a core, swapped each pair; geometric mean",
    )
    ap.add_argument("args", nargs=argparse.REMAINDER, help="-- then the vah arguments")
    ns = ap.parse_args()
    args = ns.args[1:] if ns.args[:1] == ["--"] else ns.args
    if not args:
        ap.error("give the vah command after --, e.g. -- run -n 12 -c mixed -m vah")
    trees = [("this tree", SRC)]
    if ns.vs is not None:
        other = ns.vs / "src" if (ns.vs / "src" / "vah").is_dir() else ns.vs
        trees.append((str(ns.vs), other))
    if ns.together and len(trees) != 2:
        ap.error("--together needs --vs")
    if ns.pin and not ns.together:
        ap.error("--pin needs --together")
    if ns.pin and len(os.sched_getaffinity(0)) < 2:
        ap.error("--pin needs two cores")
    cores = sorted(os.sched_getaffinity(0))[:2] if ns.pin else []
    for _, src in trees:
        once(src, args)  # warm-up
    cpu: dict[str, list[float]] = {name: [] for name, _ in trees}
    peak = 0.0
    ratios: list[float] = []
    if ns.together:
        for k in range(ns.runs):
            cpus = (cores if k % 2 == 0 else cores[::-1]) if ns.pin else None
            (a, ma), (b, mb) = together([src for _, src in trees], args, cpus)
            cpu[trees[0][0]].append(a)
            cpu[trees[1][0]].append(b)
            ratios.append(a / b)
            peak = max(peak, ma, mb)
            where = f" (this tree on core {cpus[0]}, the other on {cpus[1]})" if cpus else ""
            print(f"pair: this tree {a:.2f}, {trees[1][0]} {b:.2f} CPU s, ratio {a / b:.3f}{where}")
    for k in range(0 if ns.together else ns.runs):
        for name, src in trees if k % 2 == 0 else trees[::-1]:
            c, m = once(src, args)
            cpu[name].append(c)
            peak = max(peak, m)
    print(f"vah {' '.join(args)}")
    for name, v in cpu.items():
        v = sorted(v)
        print(
            f"{name}: CPU s median {statistics.median(v):.2f}, min {v[0]:.2f}, "
            f"max {v[-1]:.2f} ({len(v)} runs)"
        )
    print(f"peak RSS of any run: {peak:.0f} MB")
    if len(trees) == 2:
        a, b = (statistics.median(cpu[name]) for name, _ in trees)
        print(f"ratio this tree / {trees[1][0]}: {a / b:.3f}")
    if ns.pin:
        print(
            f"geometric mean of the pinned pairs' ratios: {statistics.geometric_mean(ratios):.3f}"
        )


if __name__ == "__main__":
    main()
