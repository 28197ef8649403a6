"""The command line: a thin shell over the public API (`vah.api`).

The one error boundary of the CLI (`main`): every failure caused by input prints
ONE line on stderr, ``vah: error: ...`` naming the file, field or value, and exits 2:

- a `VahError` (bad file, setting, name, endpoint, ...);
- a usage error of the argument parser (unknown command or option, ``-n abc``,
  a missing argument): typer vendors its own click, so the parser's errors are
  caught as ``typer.TyperException`` (and as ``click.ClickException`` for a typer
  built on the real click);
- a pydantic ``ValidationError`` (a value out of range: ``-n 0``, ``-s -1``);
- an ``OSError`` naming a file (an output path that cannot be written).

Anything else is a bug and keeps its traceback. Ctrl-C exits 130.
"""

from __future__ import annotations

import errno
import gc
import os
import sys

# Before numpy loads: OpenBLAS starts a thread per core at import, about 0.3 CPU s of
# every command's start, and nothing vah does uses BLAS (a user's setting wins).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from vah import tune_gc  # noqa: E402

tune_gc()  # before the imports: their allocations are counted too

import typer  # noqa: E402
from pydantic import ValidationError  # noqa: E402

from vah.cli import run_cmd  # noqa: E402, F401  (registers commands)
from vah.cli.app import app  # noqa: E402
from vah.errors import VahError, one_line, validation_message  # noqa: E402

for _mod in ("vah.cli.viz_cmd", "vah.cli.experiment_cmd", "vah.cli.attack_cmd"):
    __import__(_mod)

# typer >= 0.24 vendors click as typer._click: its ClickException derives from the public
# typer.TyperException. Older typers raise the real click's; catch both.
_USAGE: tuple[type[BaseException], ...] = (typer.TyperException,)
try:  # pragma: no cover - depends on the installed typer
    import click as _click

    _USAGE = (*_USAGE, _click.ClickException)
    _CLICK_EXIT: tuple[type[BaseException], ...] = (typer.Exit, _click.exceptions.Exit)
    _CLICK_ABORT: tuple[type[BaseException], ...] = (typer.Abort, _click.exceptions.Abort)
except ImportError:  # pragma: no cover
    _CLICK_EXIT = (typer.Exit,)
    _CLICK_ABORT = (typer.Abort,)


def error_line(err: BaseException) -> str:
    """The one line the CLI prints for an input error (without the ``vah: error:`` head)."""
    if isinstance(err, ValidationError):
        return validation_message(err)
    if isinstance(err, _USAGE):
        return _usage_line(err)
    if isinstance(err, OSError):
        name = err.filename if err.filename is not None else ""
        return one_line(f"{name}: {err.strerror or err}" if name else str(err.strerror or err))
    return one_line(str(err))


def _usage_line(err: BaseException) -> str:
    ctx = getattr(err, "ctx", None)
    path = getattr(ctx, "command_path", None) or "vah"
    if type(err).__name__ == "NoArgsIsHelpError":  # its message is the whole help page
        cmd = getattr(ctx, "command", None)
        names = sorted(getattr(cmd, "commands", {}) or {})
        what = f"a command ({', '.join(names)})" if names else "arguments"
        return one_line(f"{path}: expected {what}; see '{path} --help'")
    fmt = getattr(err, "format_message", None)
    msg = fmt() if callable(fmt) else str(err)
    return one_line(f"{path}: {msg} (see '{path} --help')")


def main(argv: list[str] | None = None) -> int:
    try:
        rv = app(args=argv, standalone_mode=False, prog_name="vah")
    except (VahError, ValidationError) as err:
        return _fail(err, argv)
    except _CLICK_EXIT as e:
        return _exit(getattr(e, "exit_code", 0), argv)
    except _CLICK_ABORT:
        print("aborted", file=sys.stderr)
        return _exit(130, argv)
    except _USAGE as err:
        return _fail(err, argv)
    except BrokenPipeError:  # `vah methods | head`: the reader left; nothing to say
        return _exit(1, argv)
    except OSError as err:
        if err.filename is None and err.errno not in (errno.ENOSPC, errno.EACCES, errno.EROFS):
            raise  # not about a file the user named: a bug
        return _fail(err, argv)
    return _exit(rv if isinstance(rv, int) else 0, argv)


def _fail(err: BaseException, argv: list[str] | None) -> int:
    print(f"vah: error: {error_line(err)}", file=sys.stderr)
    return _exit(2, argv)


def _exit(code: int, argv: list[str] | None) -> int:
    if argv is None:  # the process's own command: it ends here
        # the interpreter's last collection would walk every object still alive (0.23
        # CPU s after a 1000-robot run, timed as gc.collect() after main); frozen, they
        # are freed with the process as they would be anyway (vah's files are closed
        # before this: atomic writes)
        gc.freeze()
        sys.exit(code)
    return code


__all__ = ["app", "error_line", "main"]
