"""The compiled hot loops (``setup.py``: ``vah.planning._sipp``, ``vah.world._grid``,
``vah.verification._dump``, ``vah.sim._step``).

Each returns exactly what the Python code it stands in for returns (tests compare
them), only faster. `load` gives None when ``VAH_NATIVE=0`` is set in the environment
or when the package was built without a C compiler; the Python code then runs.
"""

from __future__ import annotations

import importlib
import os
from typing import Any


def load(name: str) -> Any:
    """The compiled module ``name``, or None (turned off, or not built)."""
    if os.environ.get("VAH_NATIVE", "1") == "0":
        return None
    try:
        return importlib.import_module(name)
    except ImportError:  # built without a compiler
        return None
