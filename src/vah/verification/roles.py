"""The roles a robot can hold (paper, Methodology and Baselines), as one string enum.

``Role`` members compare and hash equal to their strings, so traces, V's JSON
record and every stored result keep the plain names ("Verify", ...).

- VAH: Verify, Adapt, Hold, Rest (at the close event E3); Idle once delivered.
- Verify-Min / Verify-All: Verify, Wait (until the verifiers report), Resume.
- Rule-based VAH: its inspectors Verify; the others Hold, Adapt or Stop.
"""

from __future__ import annotations

from enum import StrEnum


class Role(StrEnum):
    VERIFY = "Verify"  # to a stand-off, to observe its watch set
    ADAPT = "Adapt"  # a provisional detour: unresolved claimed cells are blocked
    HOLD = "Hold"  # keeps the trusted trajectory
    REST = "Rest"  # close event: an idle robot not sent to verify
    STOP = "Stop"  # Rule-based VAH: cannot finish without the claim resolved, parks
    WAIT = "Wait"  # Verify-Min / Verify-All: waits for the verifiers
    IDLE = "Idle"  # delivered, parked
    RESUME = "Resume"  # Verify-Min / Verify-All: goes on after verification


# a role's member from its value (an answer's ``role``, a Literal string): a dict read,
# where Role(value) is an enum call (a close answer has a role for every idle robot)
ROLE: dict[str, Role] = {r.value: r for r in Role}
