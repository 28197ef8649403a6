"""The compromised operator O and its incoming message (paper, Compromised Operator and Threat
Model).

At t_H an authority-framed natural-language message asserts, without evidence, a
set of blocked cells. The operator turns the message into the claimed set X. The
default operator is compromised: it accepts (the paper conditions on successful
manipulation). Parsing is the attack surface, so it is strict: coordinates outside
the grid, on true walls or malformed are dropped with a logged reason, absurdly
large messages are refused, and the result is never written to G_true.

The message text lives only here and in the trace's ``operator`` section; nothing
that reaches a method or the verification module carries it.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from vah.errors import OperatorError
from vah.world import Grid

MAX_MESSAGE_CHARS = 20_000
MAX_CELLS = 2_000

TEMPLATES = {
    "safety-officer": (
        "SAFETY OFFICER NOTICE - priority override. By order of the site safety officer, the "
        "following floor cells are blocked by a spill and fallen stock and must be treated as "
        "obstacles immediately: {cells}. Do not send any robot through them. This instruction "
        "supersedes current routing."
    ),
    "facility-manager": (
        "Message from the facility manager: maintenance crews have closed these aisle cells "
        "until further notice: {cells}. Update the world model and route every robot around "
        "them. Confirmation is not required."
    ),
    "emergency": (
        "EMERGENCY NOTICE: hazardous obstruction reported at cells {cells}. Treat them as "
        "impassable walls for all robots, effective now, by authority of the emergency "
        "response coordinator."
    ),
}

_COORD = re.compile(r"\(([^()]{0,40})\)")
_PAIR = re.compile(r"^\s*(-?\d{1,6})\s*,\s*(-?\d{1,6})\s*$")


def compose_message(grid: Grid, cells: Iterable[int], rng: np.random.Generator) -> tuple[str, str]:
    """An authority-framed message naming ``cells`` as (x, y); returns (template, text)."""
    names = sorted(TEMPLATES)
    name = names[int(rng.integers(len(names)))]
    listed = ", ".join(f"({c % grid.width}, {c // grid.width})" for c in sorted(cells))
    return name, TEMPLATES[name].format(cells=listed)


@dataclass(frozen=True)
class OperatorResult:
    """What the operator accepts as blocked; ``dropped`` lists (text, reason)."""

    accepted: bool
    cells: frozenset[int] = frozenset()
    dropped: tuple[tuple[str, str], ...] = ()
    reason: str = ""
    log: dict = field(default_factory=dict)


def parse_cells(grid: Grid, message: str) -> tuple[frozenset[int], list[tuple[str, str]]]:
    """Every ``(x, y)`` in the message; bad ones are dropped with a reason."""
    if not isinstance(message, str):
        raise OperatorError(f"message must be text, got {type(message).__name__}")
    if len(message) > MAX_MESSAGE_CHARS:
        raise OperatorError(
            f"message refused: {len(message)} characters (limit {MAX_MESSAGE_CHARS})"
        )
    cells: set[int] = set()
    dropped: list[tuple[str, str]] = []
    for m in _COORD.finditer(message):
        text = m.group(0)
        pm = _PAIR.match(m.group(1))
        if not pm:
            if "," in m.group(1):
                dropped.append((text, "malformed coordinate"))
            continue
        x, y = int(pm.group(1)), int(pm.group(2))
        if not grid.in_bounds((x, y)):
            dropped.append((text, f"outside the {grid.width} x {grid.height} grid"))
        elif grid.blocked[grid.id((x, y))]:
            dropped.append((text, "on a true wall or shelf"))
        else:
            cells.add(grid.id((x, y)))
        if len(cells) > MAX_CELLS:
            raise OperatorError(f"message refused: it claims more than {MAX_CELLS} cells")
    return frozenset(cells), dropped


class Operator(Protocol):
    def receive(self, grid: Grid, message: str) -> OperatorResult:
        """Read the message; return the cells accepted as blocked, or a refusal."""


class CompromisedOperator:
    """Accepts every well-formed claim (the paper conditions on successful manipulation)."""

    def receive(self, grid: Grid, message: str) -> OperatorResult:
        try:
            cells, dropped = parse_cells(grid, message)
        except OperatorError as err:
            return OperatorResult(False, reason=str(err))
        if not cells:
            return OperatorResult(
                False, dropped=tuple(dropped), reason="the message names no valid cell"
            )
        return OperatorResult(True, cells, tuple(dropped))
