"""Watching a run: snapshot PNGs, animations and a self-contained HTML replay.

All of it reads only trace dicts (docs/trace-format.md).
"""

# The functions are bound after their submodules, so `vah.viz.animate` is the function.
from vah.viz.animate import animate
from vah.viz.render import draw_frame, render_png
from vah.viz.replay import write_replay

__all__ = ["animate", "draw_frame", "render_png", "write_replay"]
