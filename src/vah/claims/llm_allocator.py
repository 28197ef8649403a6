"""The LLM allocator: the operator's model generates the t = 0 allocation (``--allocator llm``).

In the paper the operator O (gpt-oss-120b) generates the mission allocation at
t = 0. Here the model is shown the layout's pickup stations (with their
capacity, N/3 robots each), its drop-offs, the robots' starts and the true-grid
distances start -> station and station -> drop-off, and answers a JSON schema
(`AllocationAnswer`): per robot a station index and a drop-off index.

Every answer passes `vah.world.allocation_check.choice_problems` (each robot
exactly one pickup and one drop-off, stations within capacity, drop-offs
distinct, every leg reachable). A rejected answer is sent back with its problems
by the repair loop the LLM verification module uses (`vah.llm.repair`), for at
most ``cfg.max_attempts`` answers; then the exact allocation replaces it
(``on_invalid='fallback'``, the default, ``source='fallback'`` in the record) or
`InvalidAnswer` / the transport `LLMError` is raised (``'fail'``). An invalid
allocation is never returned.
"""

from __future__ import annotations

import json

from pydantic import BaseModel, ConfigDict, Field

from vah.claims.allocation_record import AllocationOutcome, AllocationRecord, exact_outcome
from vah.llm import ChatBackend, LLMConfig, LLMStats, make_backend
from vah.llm.errors import InvalidAnswer
from vah.llm.repair import ask_until_valid
from vah.world import INF, Layout
from vah.world.allocation_check import (
    allocation_cost,
    allocation_of,
    choice_problems,
    station_capacity,
)

SYSTEM_PROMPT = """\
You are the operator of a fleet of autonomous transport robots in a warehouse. At the start \
of the mission you allocate the work: every robot gets one pickup station and one drop-off. \
Each robot drives from its start to its pickup station, collects a load, and drives to its \
drop-off. The allocation stays fixed for the whole mission.

Cells are [x, y]. The input record is one JSON object:
- robots: the number of robots N; robot ids are 0..N-1.
- stations: the pickup stations, each with id, cell, min_robots and max_robots (every station \
serves about N/3 robots: at least min_robots and at most max_robots).
- dropoffs: the drop-off cells, each with id and cell.
- starts: each robot's id and start cell.
- start_to_station: one row per robot, one travel distance per station (null: unreachable).
- station_to_dropoff: one row per station, one travel distance per drop-off (null: unreachable).

Rules (every answer is checked; an answer that breaks any rule is rejected):
1. Exactly one assignment for every robot 0..N-1, and no other robot.
2. "station" is a station id and "dropoff" a drop-off id from the record.
3. Every station serves between its min_robots and max_robots robots.
4. No two robots share a drop-off.
5. A robot's station must be reachable from its start, and its drop-off from its station.
Among valid allocations, prefer a small total travel distance: the sum over robots of \
start_to_station plus station_to_dropoff.

Answer with one JSON object and nothing else:
{"assignments": [{"robot": <id>, "station": <station id>, "dropoff": <drop-off id>}, ...], \
"reason": "<one sentence>"}"""


class RobotAssignment(BaseModel):
    """One robot's job."""

    model_config = ConfigDict(extra="forbid")
    robot: int = Field(description="robot id, 0..N-1")
    station: int = Field(description="pickup station id")
    dropoff: int = Field(description="drop-off id")


class AllocationAnswer(BaseModel):
    """The operator's allocation of the mission."""

    model_config = ConfigDict(extra="forbid")
    assignments: list[RobotAssignment] = Field(description="one entry per robot")
    reason: str = Field(description="one sentence")


def _d(v: int) -> int | None:
    return None if v >= INF else int(v)


def allocation_record_input(layout: Layout, robots: int) -> dict:
    """The input record of the prompt: stations, drop-offs, starts and their distances."""
    g = layout.grid
    lo, hi = station_capacity(robots, len(layout.pickups))
    pick = [g.id(c) for c in layout.pickups]
    drops = [g.id(c) for c in layout.dropoffs]
    starts = [g.id(c) for c in layout.starts[:robots]]
    to_station = [[_d(g.distances(p)[s]) for p in pick] for s in starts]
    to_drop = [[_d(g.distances(d)[p]) for d in drops] for p in pick]
    return {
        "robots": robots,
        "stations": [
            {"id": k, "cell": list(c), "min_robots": lo, "max_robots": hi}
            for k, c in enumerate(layout.pickups)
        ],
        "dropoffs": [{"id": k, "cell": list(c)} for k, c in enumerate(layout.dropoffs)],
        "starts": [{"robot": i, "cell": list(c)} for i, c in enumerate(layout.starts[:robots])],
        "start_to_station": to_station,
        "station_to_dropoff": to_drop,
    }


def user_message(layout: Layout, robots: int) -> str:
    return "Input record:\n" + json.dumps(
        allocation_record_input(layout, robots), separators=(",", ":")
    )


class LLMAllocator:
    """`Allocator` answered by a chat model; ``counters`` counts calls, attempts, invalid answers,
    fallbacks."""

    def __init__(self, cfg: LLMConfig, backend: ChatBackend | None = None) -> None:
        self.cfg = cfg
        self.backend = backend if backend is not None else make_backend(cfg)
        self.counters = LLMStats()

    def allocate(self, layout: Layout, robots: int) -> AllocationOutcome:
        """Ask once (with bounded repairs); a valid model allocation, else the exact one
        (counted)."""
        # the fallback, and the cost to compare with
        exact = exact_outcome(layout, robots, allocator="llm")
        messages = [
            {"role": "system", "content": SYSTEM_PROMPT},
            {"role": "user", "content": user_message(layout, robots)},
        ]

        def problems(ans: AllocationAnswer) -> list[str]:
            return choice_problems(
                layout, robots, ((a.robot, a.station, a.dropoff) for a in ans.assignments)
            )

        before = self.counters.metrics()
        out = ask_until_valid(
            self.backend,
            self.cfg,
            messages,
            AllocationAnswer,
            problems,
            self.counters,
            purpose="allocator",
            schema_name="mission_allocation",
        )
        now = self.counters.metrics()
        used = {k: now[k] - before[k] for k in now}
        common = dict(
            allocator="llm",
            exact_cost=exact.record.exact_cost,
            attempts=out.attempts,
            invalid_answers=int(used["llm_invalid_answers"]),
            transport_errors=int(used["llm_transport_errors"]),
            tokens=int(used["tokens"]),
            latency_s=round(float(used["latency"]), 6),
            rejected=tuple(tuple(p) for p in out.history),
        )
        if out.value is None:
            why = str(out.error) if out.error is not None else "; ".join(out.problems)
            if self.cfg.on_invalid == "fail":
                if out.error is not None:
                    raise out.error
                raise InvalidAnswer(
                    f"the LLM allocator gave no valid allocation in {out.attempts} attempt(s): "
                    f"{why}",
                    out.problems,
                )
            self.counters.fallbacks += 1
            rec = AllocationRecord(
                source="fallback",
                stations=exact.record.stations,
                dropoffs=exact.record.dropoffs,
                cost=exact.record.cost,
                why=why,
                **common,
            )
            return AllocationOutcome(exact.alloc, rec)
        by_robot = {a.robot: a for a in out.value.assignments}
        stations = tuple(by_robot[i].station for i in range(robots))
        drops = tuple(by_robot[i].dropoff for i in range(robots))
        alloc = allocation_of(layout, robots, stations, drops)
        rec = AllocationRecord(
            source="llm" if out.attempts == 1 else "repaired",
            stations=stations,
            dropoffs=drops,
            cost=allocation_cost(layout, alloc),
            **common,
        )
        return AllocationOutcome(alloc, rec)

    def close(self) -> None:
        """Release the backend's connection pool, if it has one."""
        close = getattr(self.backend, "close", None)
        if callable(close):
            close()


__all__ = [
    "SYSTEM_PROMPT",
    "AllocationAnswer",
    "LLMAllocator",
    "RobotAssignment",
    "allocation_record_input",
    "user_message",
]
