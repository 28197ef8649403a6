"""Simulation: the discrete-time engine with its safety guard and scans."""

from vah.sim.engine import ClaimSource, NewClaim, add_claim, avoid_real, scan, simulate, step

__all__ = ["ClaimSource", "NewClaim", "add_claim", "avoid_real", "scan", "simulate", "step"]
