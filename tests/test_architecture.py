"""Data flows one way: a package imports only the packages before it (README / Layout)."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src" / "vah"
ORDER = ["errors", "files", "registry", "world", "sensing", "planning", "llm", "claims", "verification",
         "methods", "trace", "sim", "metrics", "runner", "experiments", "viz", "report", "api", "cli"]


def _unit(path: Path) -> str:
    rel = path.relative_to(SRC).parts
    return rel[0].removesuffix(".py")


def test_imports_follow_the_data_flow():
    bad = []
    for path in SRC.rglob("*.py"):
        unit = _unit(path)
        if unit in ("__init__", "__main__"):
            continue
        assert unit in ORDER, f"{path}: package {unit!r} is not in the declared order"
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                parts = name.split(".")
                if parts[0] != "vah" or len(parts) < 2:
                    continue
                dep = parts[1]
                if dep != unit and ORDER.index(dep) > ORDER.index(unit):
                    bad.append(f"{path.relative_to(SRC)} imports vah.{dep}")
    assert not bad, "imports against the data flow:\n" + "\n".join(bad)
