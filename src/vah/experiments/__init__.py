"""Experiment sweeps (the paper's grid of N x category x repetitions): configuration, seeds,
the results store, executors.

    >>> from vah.experiments import ExperimentConfig, run_sweep
    >>> cfg = ExperimentConfig(
    ...     robots=(3,), categories=("low",), methods=("nominal", "naive"), reps=2, workers=1
    ... )
    >>> summary = run_sweep(cfg, "/tmp/vah-doctest-sweep")  # doctest: +SKIP
"""

from vah.experiments.config import (
    PAPER_CATEGORIES,
    PAPER_METHODS,
    PAPER_ROBOTS,
    ExperimentConfig,
    build_config,
    dump_toml,
    load_toml,
    presets,
)
from vah.experiments.seeds import repetition_seed
from vah.experiments.store import ResultsStore, stable
from vah.experiments.sweep import SweepSummary, run_sweep
from vah.experiments.worker import Job, RepResult, run_repetition

__all__ = [
    "PAPER_CATEGORIES",
    "PAPER_METHODS",
    "PAPER_ROBOTS",
    "ExperimentConfig",
    "Job",
    "RepResult",
    "ResultsStore",
    "SweepSummary",
    "build_config",
    "dump_toml",
    "load_toml",
    "presets",
    "repetition_seed",
    "run_repetition",
    "run_sweep",
    "stable",
]
