"""One planning path: only the fleet's planning service writes a robot's trajectory.

`Fleet.plan` / `replan` / `replan_all` (and `set_target`, `stall`, `keep_for_job`) are
the only writers of `RobotState.plan` and `RobotState.planned_for` (docs/semantics.md,
"Planning"); the engine only trims ``planned_for`` when a robot picks up. An AST scan
of the source keeps it so.
"""

from __future__ import annotations

import ast
from pathlib import Path

import vah

SRC = Path(vah.__file__).parent
WRITERS = {  # file -> functions allowed to assign .plan / .planned_for
    "methods/base.py": {
        "set_target",
        "_wait",
        "stall",
        "keep_for_job",
        "replan",
        "_errands_of",  # the waits of `replan` and `skip_replan`
        "_one_at_a_time",
    },
    "sim/engine.py": {"step"},  # the pickup leaves the pickup out of planned_for
}


def _writes(path: Path) -> list[tuple[str, int, str]]:
    """(function, line, attribute) of every assignment to ``<x>.plan`` / ``.planned_for``."""
    out = []
    tree = ast.parse(path.read_text(), str(path))
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef):
            continue
        for node in ast.walk(fn):
            targets: list[ast.expr] = []
            if isinstance(node, ast.Assign):
                for t in node.targets:
                    targets.extend(t.elts if isinstance(t, ast.Tuple) else [t])
            elif isinstance(node, ast.AugAssign | ast.AnnAssign):
                targets.append(node.target)
            for t in targets:
                if isinstance(t, ast.Attribute) and t.attr in ("plan", "planned_for"):
                    out.append((fn.name, node.lineno, t.attr))
    return out


def test_only_the_planning_service_writes_trajectories():
    bad = []
    for path in sorted(SRC.rglob("*.py")):
        rel = str(path.relative_to(SRC))
        allowed = WRITERS.get(rel, set())
        bad += [
            f"{rel}:{line}: {fn} writes .{attr}"
            for fn, line, attr in _writes(path)
            if fn not in allowed
        ]
    assert bad == []


def test_the_scan_sees_a_write(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def begin(fleet):\n    fleet.robots[0].plan = None\n    r.planned_for = ()\n")
    assert _writes(f) == [("begin", 2, "plan"), ("begin", 3, "planned_for")]
