"""Simulation: the discrete-time engine with its safety guard and scans."""

from vah.sim.engine import scan, simulate, step

__all__ = ["scan", "simulate", "step"]
