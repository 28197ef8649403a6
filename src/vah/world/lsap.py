"""``linear_sum_assignment`` (the Hungarian-type solver of allocation and of V's
matching) without importing all of ``scipy.optimize``.

``from scipy.optimize import linear_sum_assignment`` runs the package's ``__init__``,
which imports linprog, minimize and their dependencies: about 0.8 s of every
process's start (every ``vah`` command, every sweep worker), while the solver itself
is one small compiled module, ``scipy.optimize._lsap``. That module is loaded
directly from its file; if scipy lays it out differently the normal import is used.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any


def _load() -> Callable[..., Any]:
    name = "scipy.optimize._lsap"
    if "scipy.optimize" in sys.modules or name in sys.modules:
        from scipy.optimize import linear_sum_assignment as lsa

        return lsa
    import scipy

    for f in sorted((Path(scipy.__path__[0]) / "optimize").glob("_lsap.*")):
        if f.suffix not in (".so", ".pyd"):
            continue
        loader = importlib.machinery.ExtensionFileLoader(name, str(f))
        spec = importlib.util.spec_from_file_location(name, f, loader=loader)
        if spec is None:
            break
        mod = importlib.util.module_from_spec(spec)
        try:
            loader.exec_module(mod)
        except ImportError:
            break
        fn = getattr(mod, "linear_sum_assignment", None)
        if callable(fn):
            return fn
        break
    from scipy.optimize import linear_sum_assignment as lsa

    return lsa


linear_sum_assignment = _load()
