"""The command line: a thin shell over the public API (`vah.api`).

Every `VahError` is printed as one line without a traceback, exit code 2.
"""

from __future__ import annotations

import sys

import click

from vah.cli import run_cmd  # noqa: F401  (registers commands)
from vah.cli.app import app
from vah.errors import VahError

for _mod in ("vah.cli.viz_cmd", "vah.cli.experiment_cmd"):
    __import__(_mod)


def main(argv: list[str] | None = None) -> int:
    try:
        rv = app(args=argv, standalone_mode=False, prog_name="vah")
    except VahError as err:
        print(f"vah: error: {err}", file=sys.stderr)
        return _exit(2, argv)
    except click.exceptions.Exit as e:
        return _exit(e.exit_code, argv)
    except click.ClickException as e:
        e.show()
        return _exit(2, argv)
    except click.exceptions.Abort:
        print("aborted", file=sys.stderr)
        return _exit(130, argv)
    return _exit(rv if isinstance(rv, int) else 0, argv)


def _exit(code: int, argv: list[str] | None) -> int:
    if argv is None:
        sys.exit(code)
    return code


__all__ = ["app", "main"]
