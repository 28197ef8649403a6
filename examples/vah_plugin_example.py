"""An example `vah` plug-in: one method and one verification module.

Load it on any command that takes ``--plugin``::

    vah methods   --plugin examples/vah_plugin_example.py
    vah verifiers --plugin examples/vah_plugin_example.py
    vah run  --plugin examples/vah_plugin_example.py -m naive-reversed -c mixed -n 9
    vah run  --plugin examples/vah_plugin_example.py -m vah --verifier counting -c low
    vah experiment --plugin examples/vah_plugin_example.py -m naive,naive-reversed,vah \
        --verifier counting -n 6 -c low --reps 3 --workers 2 -o results/plugin

A plug-in is any Python file or importable module that registers names when it is
imported; every process of a sweep (local workers, dask workers) imports it again, so
it must register at import time and have no other side effects. To install one for
good, declare it in your package's ``pyproject.toml``::

    [project.entry-points."vah.plugins"]
    my_methods = "my_package.vah_methods"
"""

from __future__ import annotations

from vah import api
from vah.methods.base import CLAIM  # the belief "plan around the whole claimed set X"


class NaiveReversed:
    """Naive Replan with the planning priority reversed: robot N-1 plans first.

    A method is a factory of controllers with three hooks (`vah.methods.base.Controller`):
    ``begin`` at t_H after the first scan, ``update`` after every step's scans, and
    ``finished`` once every job is delivered.
    """

    def begin(self, fleet) -> None:
        for r in fleet.robots:  # one RobotState per robot
            r.belief = CLAIM  # accept X as walls, like Naive Replan
        fleet.replan(
            list(reversed(range(fleet.n)))
        )  # prioritized planning: earlier = higher priority

    def update(self, fleet, seen: frozenset[int]) -> None:
        pass  # never revises its belief

    def finished(self, fleet) -> bool:
        return True


class CountingVerifier:
    """The default deterministic module, counting its calls (a wrapper shows the interface).

    A verifier answers ``assign(record: VInput) -> VAnswer``; whatever it answers is checked by
    `vah.verification.validate` before anything is executed, exactly as for the built-ins.
    """

    def __init__(self) -> None:
        from vah.verification import DeterministicVerifier

        self.inner = DeterministicVerifier()
        self.calls = 0

    def assign(self, record):
        self.calls += 1
        return self.inner.assign(record)


api.METHODS.register(
    "naive-reversed", "example plug-in: Naive Replan, planning priority reversed", NaiveReversed
)
api.VERIFIERS.register(
    "counting", "example plug-in: the deterministic module, counting its calls", CountingVerifier
)
