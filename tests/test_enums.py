"""Roles, beliefs and purposes are compared through their enums, never as bare strings.

`Role`, `Belief` and `Purpose` are StrEnums: a member equals its string, so a bare
``role == "Verify"`` works today and silently never matches after a typo or a rename.
An AST scan of the source rejects comparisons against the enums' string values.
"""

from __future__ import annotations

import ast
from pathlib import Path

import vah
from vah.methods.base import Belief, Purpose
from vah.verification.roles import Role

SRC = Path(vah.__file__).parent
ROLE_VALUES = {r.value for r in Role}
STATE_VALUES = {b.value for b in Belief} | {p.value for p in Purpose}  # "claim", "job", ...
# words that mark the other operand as a robot's role, belief or purpose (the lower-case
# values are common words: "claim" is also a trace key, "oracle" a method's name)
STATE_WORDS = ("belief", "purpose")


def _strings(node: ast.expr) -> list[str]:
    """The string constants ``node`` is or holds (a tuple, list or set of them)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [node.value]
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return [s for e in node.elts for s in _strings(e)]
    return []


def bare_comparisons(source: str, name: str = "<string>") -> list[str]:
    """``file:line: text`` of every comparison of a role, belief or purpose with a string."""
    out = []
    for node in ast.walk(ast.parse(source, name)):
        if not isinstance(node, ast.Compare):
            continue
        operands = [node.left, *node.comparators]
        for k, side in enumerate(operands):
            others = " ".join(ast.unparse(o) for j, o in enumerate(operands) if j != k)
            for s in _strings(side):
                state = s in STATE_VALUES and any(w in others.lower() for w in STATE_WORDS)
                if s in ROLE_VALUES or state:
                    out.append(f"{name}:{node.lineno}: {ast.unparse(node)}")
    return sorted(set(out), key=lambda h: int(h.split(":")[1]))


def test_the_scan_finds_bare_string_comparisons():
    src = """
if fleet.robots[i].role == "Verify": pass
if a.role in ("Adapt", "Hold"): pass
if r.belief != "unresolved": pass
if "idle" == r.purpose: pass
if role == Role.VERIFY: pass
if e["type"] == "claim": pass
if method in ("nominal", "oracle"): pass
"""
    hits = bare_comparisons(src)
    assert [h.split(":")[1] for h in hits] == ["2", "3", "4", "5"]


def test_no_role_belief_or_purpose_is_compared_as_a_bare_string():
    hits = [
        h
        for path in sorted(SRC.rglob("*.py"))
        for h in bare_comparisons(path.read_text(), str(path.relative_to(SRC)))
    ]
    assert hits == []
