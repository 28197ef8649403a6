"""Methods are chosen by name (Gymnasium-style ``register`` / ``make``)."""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass

from vah.errors import RegistryError


@dataclass(frozen=True)
class Spec:
    name: str
    summary: str
    factory: Callable
    verifies: bool = False  # dispatches robots to look at the claim


class Registry:
    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._specs: dict[str, Spec] = {}

    def register(self, name: str, summary: str, factory: Callable, **kw) -> None:
        if name in self._specs:
            raise RegistryError(f"{self.kind} {name!r} is already registered")
        self._specs[name] = Spec(name, summary, factory, **kw)

    def spec(self, name: str) -> Spec:
        try:
            return self._specs[name]
        except KeyError:
            close = difflib.get_close_matches(name, self._specs, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise RegistryError(
                f"unknown {self.kind} {name!r}{hint} (known: {', '.join(self._specs)})"
            ) from None

    def make(self, name: str, **kw):
        return self.spec(name).factory(**kw)

    def names(self) -> list[str]:
        return list(self._specs)

    def specs(self) -> list[Spec]:
        return list(self._specs.values())

    def __contains__(self, name: str) -> bool:
        return name in self._specs



