"""The optional compiled search (vah.planning._sipp); everything else is in pyproject.toml.

Without a C compiler the build skips it (``optional=True``) and the planner runs its
Python search, which gives the same trajectories (docs/semantics.md, "Compiled search").
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "vah.planning._sipp",
            ["src/vah/planning/_sipp.c"],
            extra_compile_args=["-O2"],
            optional=True,
        )
    ]
)
