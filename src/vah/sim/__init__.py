"""Simulation: the discrete-time engine with its safety guard and scans."""

from vah.sim.engine import avoid_real, scan, simulate, step

__all__ = ["avoid_real", "scan", "simulate", "step"]
