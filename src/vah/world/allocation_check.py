"""Rules every t = 0 allocation must follow, whoever produced it (paper, Threat Model; SPEC.md /
Operator and claims), checked alike for the exact, LLM and pinned allocations.

An allocation is valid when every robot 0..N-1 has exactly one pickup station and
one drop-off; each station serves N/3 robots, read as between floor(N/S) and
ceil(N/S) of them (S stations, the quotas of the exact allocator up to which
stations take the extra robot); drop-offs are distinct layout drop-offs (on a
layout with ``paired_dropoffs``, robot i's is drop-off i); and every robot can reach its pickup from
its start and its drop-off from its
pickup on the true grid. The checks are pure functions of the layout, so the
LLM allocator's answers and the exact allocator's output pass the same rules.

A *choice* is what an allocator decides: per robot a station index and a
drop-off index (``Choice``); `allocation_of` turns a valid one into an
`Allocation`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence

from vah.world.allocation import Allocation, Job
from vah.world.grid import INF
from vah.world.layout import Layout

#: Problems reported per check; more are summarised, so a huge answer gives a short repair message.
MAX_PROBLEMS = 20


def station_capacity(robots: int, stations: int) -> tuple[int, int]:
    """(floor, ceil) of N / S: the fewest and the most robots one pickup station serves."""
    q, r = divmod(robots, stations)
    return q, q + (1 if r else 0)


def _capped(problems: list[str]) -> list[str]:
    if len(problems) <= MAX_PROBLEMS:
        return problems
    return problems[:MAX_PROBLEMS] + [f"... and {len(problems) - MAX_PROBLEMS} more problem(s)"]


def choice_problems(
    layout: Layout, robots: int, triples: Iterable[tuple[int, int, int]]
) -> list[str]:
    """Problems of (robot, station index, drop-off index) triples; empty when they are valid.

    Checks ids and duplicates first; only a well-formed choice is checked against the
    capacity, distinctness and reachability rules (`allocation_problems`).
    """
    per_robot: dict[int, list[tuple[int, int]]] = {}
    problems: list[str] = []
    ns, nd = len(layout.pickups), len(layout.dropoffs)
    for robot, station, drop in triples:
        if not 0 <= robot < robots:
            problems.append(f"robot {robot} does not exist (robots are 0..{robots - 1})")
            continue
        per_robot.setdefault(robot, []).append((station, drop))
        if not 0 <= station < ns:
            problems.append(
                f"robot {robot}: station {station} does not exist (stations are 0..{ns - 1})"
            )
        if not 0 <= drop < nd:
            problems.append(
                f"robot {robot}: drop-off {drop} does not exist (drop-offs are 0..{nd - 1})"
            )
    for robot, got in sorted(per_robot.items()):
        if len(got) > 1:
            problems.append(
                f"robot {robot} is assigned {len(got)} times; give each robot exactly one "
                "assignment"
            )
    missing = [i for i in range(robots) if i not in per_robot]
    if missing:
        shown = ", ".join(map(str, missing[:MAX_PROBLEMS])) + (
            ", ..." if len(missing) > MAX_PROBLEMS else ""
        )
        problems.append(f"{len(missing)} robot(s) have no assignment: {shown}")
    if problems:
        return _capped(problems)
    stations = [per_robot[i][0][0] for i in range(robots)]
    drops = [per_robot[i][0][1] for i in range(robots)]
    return allocation_problems(layout, allocation_of(layout, robots, stations, drops))


def allocation_of(
    layout: Layout, robots: int, stations: Sequence[int], dropoffs: Sequence[int]
) -> Allocation:
    """The `Allocation` of a choice (indices into ``layout.pickups`` / ``layout.dropoffs``); not
    checked."""
    g = layout.grid
    starts = tuple(g.id(c) for c in layout.starts[:robots])
    jobs = tuple(
        Job(g.id(layout.pickups[s]), g.id(layout.dropoffs[d]), s)
        for s, d in zip(stations, dropoffs, strict=True)
    )
    return Allocation(starts, jobs)


def choice_of(layout: Layout, alloc: Allocation) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The inverse of `allocation_of`: per robot its station index and drop-off index."""
    g = layout.grid
    index = {g.id(c): j for j, c in enumerate(layout.dropoffs)}
    return tuple(j.station for j in alloc.jobs), tuple(index[j.dropoff] for j in alloc.jobs)


def allocation_problems(layout: Layout, alloc: Allocation) -> list[str]:
    """Every rule ``alloc`` breaks on ``layout`` (empty when it is valid)."""
    g = layout.grid
    n = len(alloc.jobs)
    problems: list[str] = []
    if len(alloc.starts) != n:
        return [f"{len(alloc.starts)} starts for {n} jobs"]
    if n < 1 or n > len(layout.starts):
        return [f"{n} robots, but the layout has {len(layout.starts)} start cells"]
    expected = [g.id(c) for c in layout.starts[:n]]
    if list(alloc.starts) != expected:
        problems.append("the robots' starts are not the layout's first start cells")
    pickups = [g.id(c) for c in layout.pickups]
    dropoffs = {g.id(c) for c in layout.dropoffs}
    lo, hi = station_capacity(n, len(pickups))
    load = Counter(j.station for j in alloc.jobs)
    for s in range(len(pickups)):
        if load[s] > hi:
            problems.append(
                f"station {s} serves {load[s]} robots, over its capacity of {hi} (N/3 per station)"
            )
        elif load[s] < lo:
            problems.append(
                f"station {s} serves {load[s]} robots, fewer than {lo} (N/3 per station)"
            )
    for i, j in enumerate(alloc.jobs):
        if not 0 <= j.station < len(pickups) or j.pickup != pickups[j.station]:
            problems.append(
                f"robot {i}: pickup {g.cell(j.pickup)} is not station {j.station}'s cell"
            )
        if j.dropoff not in dropoffs:
            problems.append(f"robot {i}: {g.cell(j.dropoff)} is not a drop-off")
    users: dict[int, list[int]] = {}
    for i, j in enumerate(alloc.jobs):
        users.setdefault(j.dropoff, []).append(i)
    for cell, rs in users.items():
        if len(rs) > 1:
            problems.append(
                f"drop-off {g.cell(cell)} is given to robots {', '.join(map(str, rs))}; "
                "each robot needs its own drop-off"
            )
    if layout.paired_dropoffs:
        for i, j in enumerate(alloc.jobs):
            if i < len(layout.dropoffs) and j.dropoff != g.id(layout.dropoffs[i]):
                problems.append(
                    f"robot {i}: its drop-off is fixed to drop-off {i} {layout.dropoffs[i]} "
                    f"(the scenario pairs them), not {g.cell(j.dropoff)}"
                )
    for i, (st, j) in enumerate(zip(alloc.starts, alloc.jobs, strict=True)):
        if g.distances(j.pickup)[st] >= INF:
            problems.append(
                f"robot {i} cannot reach its pickup {g.cell(j.pickup)} from its start {g.cell(st)}"
            )
        elif g.distances(j.dropoff)[j.pickup] >= INF:
            problems.append(
                f"robot {i} cannot reach its drop-off {g.cell(j.dropoff)} from its pickup"
            )
    return _capped(problems)


def allocation_cost(layout: Layout, alloc: Allocation) -> int:
    """Sum over robots of d(start, pickup) + d(pickup, drop-off) on the true grid (a valid
    allocation)."""
    g = layout.grid
    total = 0
    for st, j in zip(alloc.starts, alloc.jobs, strict=True):
        a, b = g.distances(j.pickup)[st], g.distances(j.dropoff)[j.pickup]
        if a >= INF or b >= INF:
            raise ValueError("allocation_cost of an allocation with an unreachable leg")
        total += a + b
    return total


__all__ = [
    "MAX_PROBLEMS",
    "allocation_cost",
    "allocation_of",
    "allocation_problems",
    "choice_of",
    "choice_problems",
    "station_capacity",
]
