"""Sensing: line-of-sight observation within Chebyshev radius rho (paper, Environment; SPEC.md /
Sensing)."""

from vah.sensing.visibility import Visibility, bresenham, visibility

__all__ = ["Visibility", "bresenham", "visibility"]
