"""The public Python API; the CLI is a thin shell over it.

    >>> from vah import api
    >>> cfg = api.RunConfig(robots=6, seed=1, category="low", method="naive")
    >>> result = api.run(cfg)
    >>> result.status, result.metrics["soc"] is not None
    ('ok', True)

Bring your own method or verifier: register it on ``METHODS`` / ``VERIFIERS`` in a module
and load that module with ``load_plugin("my_methods.py")`` (the CLI's ``--plugin``; sweeps
load ``ExperimentConfig.plugins`` in every worker). See ``examples/vah_plugin_example.py``.
"""

from __future__ import annotations

from pathlib import Path

from vah.claims import CATEGORIES
from vah.errors import ConfigError
from vah.methods import METHODS
from vah.registry import load_plugin, load_plugins, loaded_plugins
from vah.runner import RunConfig, RunResult, run
from vah.runner import run_methods as _run_methods
from vah.runner.scenario import get_layout, get_scenario
from vah.trace import check_trace, load_trace, validate_trace, write_trace
from vah.trace.io import write_text_atomic
from vah.verification import VERIFIERS
from vah.world import Layout, load_layout


def check_config(cfg: RunConfig) -> None:
    """Fail early, with the field named, on an unknown method, category, verifier, operator or
    allocator."""
    from vah.claims import OPERATORS
    from vah.claims.allocation import ALLOCATORS
    from vah.verification import VERIFIERS

    METHODS.spec(cfg.method)
    VERIFIERS.spec(cfg.verifier)
    OPERATORS.spec(cfg.operator)
    ALLOCATORS.spec(cfg.allocator)
    if cfg.category != "none":
        CATEGORIES.spec(cfg.category)


def run_methods(cfg: RunConfig, methods: list[str], **method_kw) -> list[RunResult]:
    """Every method on one shared injection; ``method_kw`` (e.g. ``verifier=``) goes to VAH."""
    check_config(cfg)
    for m in methods:
        METHODS.spec(m)
    return _run_methods(cfg, methods, **method_kw)[1]


def llm_config(**overrides):
    """An `LLMConfig` from VAH_LLM_BASE_URL / VAH_LLM_MODEL, with non-None overrides."""
    from vah.llm import LLMConfig

    return LLMConfig.from_env(**overrides)


def write_side_file(layout: Layout, path: str | Path) -> None:
    """Write the layout's stations as a side file whose ``map`` points at its grid."""
    import os

    path = Path(path)
    name = None
    if layout.map_path:
        name = os.path.relpath(Path(layout.map_path).resolve(), path.resolve().parent)
    write_text_atomic(path, layout.to_toml(name))


def layout_text(layout: Layout) -> str:
    g = layout.grid
    rows = [
        ["#" if g.blocked[y * g.width + x] else "." for x in range(g.width)]
        for y in range(g.height)
    ]
    for x, y in layout.starts:
        rows[y][x] = "S"
    for x, y in layout.dropoffs:
        rows[y][x] = "D"
    for x, y in layout.pickups:
        rows[y][x] = "P"
    return "\n".join("".join(r) for r in rows)


def write_replay(traces: list[dict], path: str | Path) -> None:
    try:
        from vah.viz.replay import write_replay as _w
    except ImportError as err:  # pragma: no cover
        raise ConfigError(f"replays are not available: {err}") from None
    _w(traces, path)


__all__ = [
    "CATEGORIES",
    "METHODS",
    "VERIFIERS",
    "RunConfig",
    "RunResult",
    "check_config",
    "check_trace",
    "get_layout",
    "get_scenario",
    "layout_text",
    "load_layout",
    "load_plugin",
    "load_plugins",
    "loaded_plugins",
    "load_trace",
    "run",
    "run_methods",
    "validate_trace",
    "write_replay",
    "write_side_file",
    "write_trace",
]
