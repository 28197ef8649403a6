"""The optional compiled hot loops; everything else is in pyproject.toml.

vah.planning._sipp holds the planner's search loop, its hold check and the
reservation table's per-cell loops; vah.world._grid the distance maps (BFS, repair,
point A*, BFS rows); vah.verification._dump the JSON of V's large input records and of
trace files; vah.sim._step the engine's per-step loops over every robot. Without a C
compiler the build skips them (``optional=True``) and the Python code runs, which gives
the same results (docs/semantics.md, Planner).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            name,
            [source],
            extra_compile_args=["-O2"],
            depends=["src/vah/world/_csr.h", "src/vah/planning/_traj.h"],
            optional=True,
        )
        for name, source in (
            ("vah.planning._sipp", "src/vah/planning/_sipp.c"),
            ("vah.world._grid", "src/vah/world/_grid.c"),
            ("vah.verification._dump", "src/vah/verification/_dump.c"),
            ("vah.sim._step", "src/vah/sim/_step.c"),
        )
    ]
)
