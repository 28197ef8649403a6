"""The record of a t = 0 allocation: what was chosen and how (the trace's ``allocation``).

Shared by the registry (`vah.claims.allocation`) and the LLM allocator
(`vah.claims.llm_allocator`), which import this module and not each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from vah.world import Allocation, Job, Layout, allocate
from vah.world.allocation_check import allocation_cost, choice_of

Source = Literal["exact", "llm", "repaired", "fallback"]


class AllocationRecord(BaseModel):
    """How the t = 0 allocation was obtained (the trace's ``allocation`` section)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    allocator: str = Field(description="The allocator asked (a name of `ALLOCATORS`).")
    source: Source = Field(
        description="'exact': the exact solver; 'llm': the model's first answer was valid; "
        "'repaired': valid after repairs; 'fallback': no valid answer, the exact "
        "allocation replaced it."
    )
    stations: tuple[int, ...] = Field(description="Per robot, the index of its pickup station.")
    dropoffs: tuple[int, ...] = Field(description="Per robot, the index of its drop-off.")
    cost: int = Field(
        description="Sum of d(start, pickup) + d(pickup, drop-off) of the allocation used."
    )
    exact_cost: int = Field(description="The same sum for the exact allocation.")
    attempts: int = Field(
        0, description="Answers asked of the model (first plus repairs); 0 for 'exact'."
    )
    invalid_answers: int = Field(
        0, description="Model answers rejected by parsing or by the allocation rules."
    )
    transport_errors: int = Field(
        0, description="Exchanges that failed after the client's retries."
    )
    tokens: int = Field(0, description="Tokens of all exchanges.")
    latency_s: float = Field(0.0, description="Seconds spent in exchanges (volatile).")
    rejected: tuple[tuple[str, ...], ...] = Field(
        (), description="The problems of each rejected answer."
    )
    why: str | None = Field(None, description="Why the fallback was taken, when it was.")

    @property
    def fallback(self) -> bool:
        return self.source == "fallback"

    def trace_section(self) -> dict:
        """The trace's ``allocation`` object (per-robot choices are in ``robots`` already)."""
        return self.model_dump(mode="json", exclude={"stations", "dropoffs"})

    def metrics(self) -> dict[str, int | float]:
        """Run metrics of a non-exact allocator: its cost, the exact cost and the gap (sum of
        distances)."""
        return {
            "allocation_cost": self.cost,
            "allocation_exact_cost": self.exact_cost,
            "allocation_gap": self.cost - self.exact_cost,
            "allocation_fallback": int(self.fallback),
            "allocation_attempts": self.attempts,
            "allocation_invalid_answers": self.invalid_answers,
        }


@dataclass(frozen=True)
class AllocationOutcome:
    alloc: Allocation
    record: AllocationRecord


def exact_outcome(layout: Layout, robots: int, allocator: str = "exact") -> AllocationOutcome:
    """The exact allocation and its record.

    On a layout with ``paired_dropoffs`` (a MovingAI scenario) robot i's drop-off is
    ``layout.dropoffs[i]``: the stations come from the same first assignment (robots to
    station slots by d(start, pickup)) and the drop-off assignment is not solved.
    """
    alloc = allocate(layout, robots)
    if layout.paired_dropoffs:
        g = layout.grid
        alloc = Allocation(
            alloc.starts,
            tuple(
                Job(j.pickup, g.id(layout.dropoffs[i]), j.station) for i, j in enumerate(alloc.jobs)
            ),
        )
    cost = allocation_cost(layout, alloc)
    st, dr = choice_of(layout, alloc)
    return AllocationOutcome(
        alloc,
        AllocationRecord(
            allocator=allocator,
            source="exact",
            stations=st,
            dropoffs=dr,
            cost=cost,
            exact_cost=cost,
        ),
    )


__all__ = ["AllocationOutcome", "AllocationRecord", "Source", "exact_outcome"]
