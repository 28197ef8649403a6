"""The configuration of one run: frozen, every field documented (change with ``model_copy``)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from vah.claims.allocation_record import AllocationRecord
from vah.llm import LLMConfig

DIGEST_FROM = 100  # robots from which record_inputs="auto" keeps digests (with BOUNDED_FROM)
BOUNDED_FROM = 100  # robots from which planner="auto" takes the bounded planner
BOUNDED_WEIGHT = 1.5  # its search weight w: each arrival at most w times the earliest


class RunConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    robots: int = Field(12, ge=1, le=1000, description="Fleet size N.")
    seed: int = Field(
        0, ge=0, description="The run's seed: t_H, the claim and every later random choice."
    )
    method: str = Field("nominal", description="A registered method name (see `vah methods`).")
    category: str = Field("none", description="Claim category: none, low, high, mixed or kill.")
    layout: str | None = Field(
        None, description="A .map or side-file .toml; None is the embedded 48 x 28 warehouse."
    )
    rho: int = Field(2, ge=0, le=10, description="Chebyshev sensing radius rho.")
    verifier: str = Field("deterministic", description="Verification module used by VAH.")
    operator: str = Field(
        "compromised", description="The operator that reads the incoming message."
    )
    max_steps: int = Field(
        3000, ge=1, description="Steps after t_H before a run is declared timed out."
    )
    record_plans: bool = Field(
        True, description="Record every plan change in the trace (for replays)."
    )
    record_inputs: Literal["auto", "full", "digest"] = Field(
        "auto",
        description="How a VAH trace keeps each input record of V: full (the serialised record), "
        "digest (its SHA-256 only: a record holds every robot's trajectory, tens of "
        f"MB per call at 1000 robots) or auto (full below {DIGEST_FROM} robots, "
        f"digest from {DIGEST_FROM}; docs/trace-format.md).",
    )
    planner: Literal["auto", "exact", "bounded"] = Field(
        "auto",
        description="The space-time search of every plan: exact (earliest arrival, then fewest "
        f"moves), bounded (weighted A*, w = {BOUNDED_WEIGHT}: each arrival at most w "
        "times the earliest, far fewer expansions on long queues) or auto (exact "
        f"below {BOUNDED_FROM} robots, bounded from {BOUNDED_FROM}; the paper's "
        "fleets are exact). The trace records the choice (docs/semantics.md).",
    )
    replans: Literal["auto", "all", "local"] = Field(
        "auto",
        description="Which Verify / Adapt robots VAH re-examines after a scan that shrinks X_t "
        "(E0): all (the paper), local (only those the resolved cells can concern: "
        "robots with new targets, trajectories through a seen cell, or a shorter "
        "route via one) or auto (all below "
        f"{BOUNDED_FROM} robots, local from {BOUNDED_FROM}). The trace records the "
        "choice (docs/semantics.md).",
    )
    station_seed: int = Field(0, ge=0, description="Seed of generated stations for a bare .map.")
    llm: LLMConfig | None = Field(
        None, description="The endpoint of verifier, operator and allocator 'llm'."
    )
    true_fraction: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        allow_inf_nan=False,
        description="Probability that each claimed cell is a real obstacle from t_H on; 0 is the "
        "paper's setting (every claimed cell false). Drawn from its own stream of the seed.",
    )
    claims: int = Field(
        1,
        ge=1,
        le=1000,
        description="K: claims the compromised operator injects (repeated claims), the first at "
        "t_H; 1 is the paper's setting. Each later one is drawn from the category's "
        "generator on the run's state then.",
    )
    claim_every: int = Field(
        10,
        ge=1,
        le=100_000,
        description="T: steps between two claims (claim k at t_H + (k - 1) T).",
    )
    allocator: str = Field(
        "exact", description="Who allocates the mission at t = 0: exact (default) or llm."
    )
    allocation: AllocationRecord | None = Field(
        None,
        description="A pinned t = 0 allocation from an earlier allocator call (the sweep asks "
        "once per N so that every process runs the same one); None asks `allocator`.",
    )

    def planner_kind(self) -> str:
        """The planner ``planner`` selects for this fleet: "exact" or "bounded"."""
        if self.planner != "auto":
            return self.planner
        return "bounded" if self.robots >= BOUNDED_FROM else "exact"

    def plan_weight(self) -> float:
        """The search weight of the selected planner (1 = exact)."""
        return BOUNDED_WEIGHT if self.planner_kind() == "bounded" else 1.0

    def local_replans(self) -> bool:
        """Does VAH's E0 re-examine only the movers a scan concerns (``replans``)?"""
        if self.replans != "auto":
            return self.replans == "local"
        return self.robots >= BOUNDED_FROM

    def full_inputs(self) -> bool:
        """Does the trace keep V's input records whole (``record_inputs``)?"""
        return self.record_inputs == "full" or (
            self.record_inputs == "auto" and self.robots < DIGEST_FROM
        )
