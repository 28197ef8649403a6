"""The verification module V (paper, Methodology): its Protocol, input record,
deterministic implementation, validator and the shared stand-off machinery.

    class VerificationModule(Protocol):
        def assign(self, record: VInput) -> VAnswer: ...

Every answer, whatever module produced it, goes through `validate` before it is
executed. Modules are chosen by name from ``VERIFIERS``.
"""

from __future__ import annotations

from functools import partial
from typing import Protocol

from vah.registry import Registry
from vah.verification.deterministic import DeterministicVerifier
from vah.verification.plus import PlusInput, PlusRobotInfo, PlusVerifier, validate_plus
from vah.verification.record import (
    Assignment,
    ClusterInfo,
    RobotInfo,
    ScanInfo,
    StandoffInfo,
    VAnswer,
    VInput,
)
from vah.verification.roles import Role
from vah.verification.standoffs import Standoffs, greedy_cover, standoffs
from vah.verification.validate import Violation, travel_time, validate


class VerificationModule(Protocol):
    """V: one call, one fresh record, assignments for exactly ``record.update``."""

    def assign(self, record: VInput) -> VAnswer: ...


VERIFIERS = Registry("verifier")
VERIFIERS.register(
    "deterministic",
    "rule-exact solver: least expected excess of the fleet over its trusted plan (default, no "
    "network)",
    DeterministicVerifier,
)


def _llm(cfg=None):
    """The LLM module over ``cfg``'s endpoint (imported only when asked for)."""
    from vah.llm import require_endpoint
    from vah.verification.llm import make_llm_verifier

    return make_llm_verifier(require_endpoint(cfg, "verifier"))


VERIFIERS.register(
    "llm",
    "an LLM over an OpenAI-compatible endpoint; answers validated, fallback deterministic",
    _llm,
)
VERIFIERS.register(
    "deterministic-plus",
    "vah-plus's rules: Hold by own sight, per-cluster timing, verifiers only where they pay "
    "(vah-plus's default)",
    PlusVerifier,
)

VERIFIERS.register(
    "deterministic-min-time",
    "rule-exact solver: minimise T, then the total detour (ablation)",
    partial(DeterministicVerifier, "time"),
)
VERIFIERS.register(
    "deterministic-detour",
    "rule-exact solver: minimise the total detour, then T (ablation)",
    partial(DeterministicVerifier, "detour"),
)

__all__ = [
    "VERIFIERS",
    "Assignment",
    "ClusterInfo",
    "DeterministicVerifier",
    "PlusInput",
    "PlusRobotInfo",
    "PlusVerifier",
    "RobotInfo",
    "ScanInfo",
    "StandoffInfo",
    "Role",
    "Standoffs",
    "VAnswer",
    "VInput",
    "VerificationModule",
    "Violation",
    "greedy_cover",
    "standoffs",
    "travel_time",
    "validate",
    "validate_plus",
]
