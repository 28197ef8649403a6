"""Metrics (paper, Metrics): pure functions of a trace."""

from vah.metrics.metrics import ccr, excess, run_metrics

__all__ = ["ccr", "excess", "run_metrics"]
