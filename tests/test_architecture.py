"""Data flows one way: a package imports only the packages before it (README / Layout), and
the module import graph of src/vah is acyclic."""

from __future__ import annotations

import ast
import re
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src" / "vah"
ORDER = [
    "errors",
    "files",
    "native",
    "registry",
    "world",
    "sensing",
    "planning",
    "llm",
    "claims",
    "verification",
    "methods",
    "trace",
    "sim",
    "metrics",
    "runner",
    "experiments",
    "viz",
    "report",
    "api",
    "cli",
]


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


def _module_name(path: Path) -> str:
    parts = ("vah", *path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _module_graph() -> dict[str, set[str]]:
    """Module -> the vah modules it imports (static, via ast; every import, lazy ones too).

    ``from vah.x import y`` is an edge to ``vah.x.y`` when that is a module, else to
    ``vah.x``; relative imports are resolved. Importing a submodule also runs its
    package's ``__init__``, but that implicit edge is left out: it is how packages work.
    """
    modules = {_module_name(p): p for p in SRC.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        is_pkg = path.name == "__init__.py"
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.split(".")[0] == "vah")
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                if mod.split(".")[0] != "vah":
                    continue
                subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in modules]
                deps.update(subs)
                if len(subs) < len(node.names):
                    deps.add(mod)
        graph[name] = {d for d in deps if d in modules and d != name}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (a list of modules, first = last), or None (iterative DFS)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    for root in sorted(graph):
        if root in state:
            continue
        path, stack = [root], [iter(sorted(graph[root]))]
        state[root] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            elif nxt not in state:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph[nxt])))
    return None


def test_the_module_import_graph_is_acyclic():
    graph = _module_graph()
    assert "vah.claims.operator" in graph and "vah.cli" in graph  # the walk found the package
    assert "vah.claims.operator" in graph["vah.claims.llm_operator"]  # an edge it must see
    cyc = _cycle(graph)
    assert cyc is None, "import cycle: " + " -> ".join(cyc)


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_packages_depend_one_way_in_the_readme_order():
    """Between packages, every edge of the module graph points back in ORDER, the README's Layout
    order."""
    readme = (SRC.parent.parent / "README.md").read_text()
    layout = readme.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    chain = layout.split("data flowing one way:", 1)[1].split(". A module imports", 1)[0]
    named = re.findall(r"`([a-z_]+)`", chain)
    assert named == ORDER, f"README's Layout names {named}, the test {ORDER}"

    def unit(mod: str) -> str | None:
        # vah/__init__ (the version) and vah/__main__ (python -m vah, calls the CLI) stand outside
        # the order
        u = mod.split(".")[1] if mod.count(".") else None
        return None if u == "__main__" else u

    bad = []
    for mod, deps in _module_graph().items():
        u = unit(mod)
        for dep in deps:
            d = unit(dep)
            if u and d and u != d and ORDER.index(d) > ORDER.index(u):
                bad.append(f"{mod} -> {dep}")
    assert not bad, "imports against the data flow:\n" + "\n".join(sorted(bad))


def test_no_issue_numbers_in_the_source():
    # docstrings and comments say what the code is for, not which ticket asked for it
    import re
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "src" / "vah"
    hits = [
        f"{p.relative_to(src)}:{i}"
        for p in sorted(src.rglob("*.py"))
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if re.search(r"\bissue \d+", line)
    ]
    assert hits == []
