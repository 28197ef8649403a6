"""Metrics (paper, Metrics): pure functions of a trace."""

from vah.metrics.metrics import ccr, excess, near_real, run_metrics

__all__ = ["ccr", "excess", "near_real", "run_metrics"]
