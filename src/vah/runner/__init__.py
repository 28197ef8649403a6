"""Runner: one configured run end to end, and every method on one shared claim."""

from vah.runner.config import RunConfig
from vah.runner.run import Injection, RunResult, inject, run, run_method, run_methods
from vah.runner.scenario import Scenario, get_layout, get_scenario

__all__ = [
    "Injection",
    "RunConfig",
    "RunResult",
    "Scenario",
    "get_layout",
    "get_scenario",
    "inject",
    "run",
    "run_method",
    "run_methods",
]
