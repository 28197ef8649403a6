"""Methods and verifiers are chosen by name (Gymnasium-style ``register`` / ``make``).

Plug-ins (``vah run --plugin my_methods.py``, or installed under the entry-point group
``vah.plugins``) are modules that call ``register`` when imported; `load_plugins` imports
them once per process and every name they register remembers its plug-in (``Spec.origin``).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass

from vah.errors import RegistryError, VahError


@dataclass(frozen=True)
class Spec:
    name: str
    summary: str
    factory: Callable
    verifies: bool = False  # dispatches robots to look at the claim
    origin: str | None = None  # the plug-in that registered it; None for the built-ins


class Registry:
    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._specs: dict[str, Spec] = {}

    def register(self, name: str, summary: str, factory: Callable, **kw) -> None:
        if name in self._specs:
            raise RegistryError(f"{self.kind} {name!r} is already registered")
        kw.setdefault("origin", _CURRENT[-1] if _CURRENT else None)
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


# ---------------------------------------------------------------- plug-ins
#: Entry-point group of installed plug-ins (``[project.entry-points."vah.plugins"]``).
PLUGIN_GROUP = "vah.plugins"
_LOADED: dict[str, object] = {}  # plug-in key (absolute file path or module name) -> its module
_CURRENT: list[str] = []  # the plug-in being imported now (names registered meanwhile are its)


def plugin_key(spec: str) -> str:
    """How a ``--plugin`` value is named everywhere: an absolute path for a file, else the module
    name.

    Sweep workers get this key, so a file plug-in resolves the same in every process.
    """
    from pathlib import Path

    s = spec.strip()
    if s.endswith(".py") or "/" in s or "\\" in s:
        return str(Path(s).expanduser().resolve())
    return s


def load_plugin(spec: str) -> object:
    """Import one plug-in (a ``.py`` file or an importable module) once per process.

    A plug-in registers on import, e.g. ``vah.api.METHODS.register(name, summary, factory)``
    or ``vah.api.VERIFIERS.register(name, summary, factory)``. Loading the same key again
    is a no-op, so the CLI, the sweep and every worker can all ask for it.
    """
    import importlib
    import importlib.util
    import sys
    from pathlib import Path

    from vah.errors import ConfigError

    key = plugin_key(spec)
    if key in _LOADED:
        return _LOADED[key]
    _CURRENT.append(key)
    try:
        if key.endswith(".py") or Path(key).is_absolute():
            path = Path(key)
            if not path.is_file():
                raise ConfigError(f"--plugin {spec}: no such file")
            import hashlib

            name = f"vah_plugin_{path.stem}_{hashlib.sha1(key.encode()).hexdigest()[:8]}"
            mspec = importlib.util.spec_from_file_location(name, path)
            if mspec is None or mspec.loader is None:
                raise ConfigError(f"--plugin {spec}: not a Python file")
            mod = importlib.util.module_from_spec(mspec)
            sys.modules[name] = mod
            try:
                mspec.loader.exec_module(mod)
            except BaseException:
                sys.modules.pop(name, None)
                raise
        else:
            mod = importlib.import_module(key)
    except ConfigError:
        raise
    except VahError as err:  # e.g. a name registered twice
        raise ConfigError(f"--plugin {spec}: {err}") from None
    except ModuleNotFoundError as err:
        if err.name and key.startswith(err.name):
            raise ConfigError(
                f"--plugin {spec}: no module named {err.name!r} (give a .py file or an importable "
                "module)"
            ) from None
        raise ConfigError(f"--plugin {spec}: {type(err).__name__}: {err}") from None
    except Exception as err:  # the plug-in's own bug: one line, its file named
        raise ConfigError(f"--plugin {spec}: {type(err).__name__}: {err}") from None
    finally:
        _CURRENT.pop()
    _LOADED[key] = mod
    return mod


def entry_point_plugins() -> list[str]:
    """``module`` names of the installed plug-ins (entry-point group ``vah.plugins``)."""
    from importlib.metadata import entry_points

    return sorted({ep.value.split(":", 1)[0] for ep in entry_points(group=PLUGIN_GROUP)})


def load_plugins(specs=(), installed: bool = True) -> list[str]:
    """Load the installed plug-ins (``installed``), then ``specs``; return their keys in order."""
    keys = []
    for s in [*(entry_point_plugins() if installed else []), *specs]:
        load_plugin(s)
        keys.append(plugin_key(s))
    return list(dict.fromkeys(keys))


def loaded_plugins() -> list[str]:
    """The keys of every plug-in loaded in this process, in load order."""
    return list(_LOADED)
