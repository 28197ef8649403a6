"""The files `vah` is given and writes: bounded reads of regular files, strict JSON and
TOML, atomic writes that cannot harm: hostile or huge input fails in one line.

Limits (README "Limits and errors"); each can be raised with its environment variable:

    VAH_MAX_FILE_BYTES      16 MiB       a map, side file or sweep config
    VAH_MAX_TRACE_BYTES     256 MiB      a trace file
    VAH_MAX_CASSETTE_BYTES  256 MiB      an LLM cassette (JSONL) replayed
    VAH_MAX_MAP_CELLS       1,048,576    width x height of a map or trace (1024 x 1024)
    VAH_MAX_TRACE_STEPS     200,000      steps of a trace read back
    VAH_MAX_FRAMES          1,000        frames of one animation (also `vah animate --max-frames`)
    VAH_MAX_IMAGE_PIXELS    50,000,000   pixels of one rendered image or animation frame
    VAH_MAX_JSON_DEPTH      64           nesting of JSON read from a file or an LLM answer

Reads refuse what is not a regular file (a directory, FIFO, device: ``/dev/zero`` would
never end) before reading a byte, and never read more than the limit. Writes go to a
temporary file beside the target and are renamed over it, so no reader sees half a file;
they follow symlinks (the link's target is written, the link stays) and refuse to replace
anything but a regular file (``--trace /dev/null`` must not turn the device into a file).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
import tempfile
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from vah.errors import ConfigError, VahError, one_line

MIB = 1 << 20

#: name -> (environment variable, default)
LIMITS: dict[str, tuple[str, int]] = {
    "file_bytes": ("VAH_MAX_FILE_BYTES", 16 * MIB),
    "trace_bytes": ("VAH_MAX_TRACE_BYTES", 256 * MIB),
    "cassette_bytes": ("VAH_MAX_CASSETTE_BYTES", 256 * MIB),
    "map_cells": ("VAH_MAX_MAP_CELLS", 1024 * 1024),
    "trace_steps": ("VAH_MAX_TRACE_STEPS", 200_000),
    "frames": ("VAH_MAX_FRAMES", 1_000),
    "image_pixels": ("VAH_MAX_IMAGE_PIXELS", 50_000_000),
    "json_depth": ("VAH_MAX_JSON_DEPTH", 64),
}


def limit(name: str) -> int:
    """The limit ``name`` (see `LIMITS`): its environment variable when set, else the default."""
    var, default = LIMITS[name]
    raw = os.environ.get(var)
    if raw is None or not raw.strip():
        return default
    raw = raw.strip().replace("_", "")
    if not (raw.isascii() and raw.isdigit() and len(raw) <= 15 and int(raw) > 0):
        raise ConfigError(
            f"environment variable {var}: expected a positive integer, got {one_line(raw, 40)!r}"
        )
    return int(raw)


def _kind(mode: int) -> str:
    for test, word in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return word
    return "not a regular file"


def read_bytes(
    path: str | Path,
    what: str,
    error: type[VahError] = ConfigError,
    max_bytes: int | None = None,
    limit_name: str = "file_bytes",
) -> bytes:
    """The bytes of the regular file ``path`` (``what`` names it in messages), at most the limit."""
    path = Path(path)
    cap = max_bytes if max_bytes is not None else limit(limit_name)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; fstat refuses it below
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except OSError as err:
        raise error(f"{path}: cannot read {what} ({err.strerror or err})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{path}: {what} is {_kind(st.st_mode)}, not a regular file")
        if st.st_size > cap:
            raise error(
                f"{path}: {what} has {st.st_size:,} bytes, over the limit of {cap:,} "
                f"(raise it with {LIMITS[limit_name][0]})"
            )
        chunks, got = [], 0
        while True:
            chunk = os.read(fd, min(MIB, cap + 1 - got))
            if not chunk:
                break
            chunks.append(chunk)
            got += len(chunk)
            if got > cap:  # the file grew while we read it
                raise error(
                    f"{path}: {what} is over the limit of {cap:,} bytes (raise it with "
                    f"{LIMITS[limit_name][0]})"
                )
        return b"".join(chunks)
    except OSError as err:
        raise error(f"{path}: cannot read {what} ({err.strerror or err})") from None
    finally:
        os.close(fd)


def read_text(
    path: str | Path,
    what: str,
    error: type[VahError] = ConfigError,
    max_bytes: int | None = None,
    limit_name: str = "file_bytes",
) -> str:
    """`read_bytes` decoded as UTF-8 (a BOM is dropped); other encodings fail naming the byte
    offset."""
    data = read_bytes(path, what, error, max_bytes, limit_name)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise error(
            f"{path}: {what} is not UTF-8 text (byte {data[err.start]:#04x} at offset {err.start})"
        ) from None


_NUMBER_DIGITS = 400  # no float vah reads needs more characters


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number vah accepts")


def _parse_float(text: str) -> float:
    if len(text) > _NUMBER_DIGITS:
        raise ValueError(f"a number with {len(text)} characters")
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"{text[:20]} is out of range")
    return v


def depth(value: Any) -> int:
    """Nesting depth of lists / dicts in ``value`` (a scalar is 0), without recursion."""
    best, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict):
            v = list(v.values())
        elif not isinstance(v, list):
            continue
        best = max(best, d)
        stack.extend((x, d + 1) for x in v if isinstance(x, list | dict))
    return best


def loads_json(
    text: str, name: str, error: type[VahError] = ConfigError, max_depth: int | None = None
) -> Any:
    """Strict JSON: no NaN / Infinity / out-of-range floats, no huge numbers, bounded nesting."""
    cap = max_depth if max_depth is not None else limit("json_depth")
    try:
        # ints keep Python's own cap (4,300 digits, a ValueError); every place that uses one
        # bounds it
        value = json.loads(text, parse_constant=_reject_constant, parse_float=_parse_float)
    except RecursionError:
        raise error(f"{name}: JSON nested too deeply (limit {cap}, VAH_MAX_JSON_DEPTH)") from None
    except json.JSONDecodeError as err:
        raise error(
            f"{name}: not JSON ({err.msg} at line {err.lineno} column {err.colno})"
        ) from None
    except ValueError as err:
        raise error(f"{name}: not usable JSON ({one_line(str(err), 120)})") from None
    d = depth(value)
    if d > cap:
        raise error(f"{name}: JSON nested {d} deep, over the limit of {cap} (VAH_MAX_JSON_DEPTH)")
    return value


def loads_toml(text: str, name: str, error: type[VahError] = ConfigError) -> dict[str, Any]:
    """TOML with the same guards as `loads_json` (deep nesting, huge numbers, non-finite floats)."""
    try:
        data = tomllib.loads(text, parse_float=_parse_float)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{name}: not valid TOML ({one_line(str(err), 160)})") from None
    except RecursionError:
        raise error(f"{name}: TOML nested too deeply") from None
    except ValueError as err:  # an integer of thousands of digits, inf / nan
        raise error(f"{name}: not usable TOML ({one_line(str(err), 120)})") from None
    cap = limit("json_depth")
    d = depth(data)
    if d > cap:
        raise error(f"{name}: TOML nested {d} deep, over the limit of {cap} (VAH_MAX_JSON_DEPTH)")
    return data


def read_json(
    path: str | Path, what: str, error: type[VahError] = ConfigError, limit_name: str = "file_bytes"
) -> Any:
    return loads_json(read_text(path, what, error, limit_name=limit_name), str(path), error)


def read_toml(path: str | Path, what: str, error: type[VahError] = ConfigError) -> dict[str, Any]:
    return loads_toml(read_text(path, what, error), str(path), error)


# -- writes ---------------------------------------------------------------------


def _target(path: str | Path, error: type[VahError]) -> Path:
    """Where a write to ``path`` lands: the symlink's target; refused unless a regular file or
    new."""
    path = Path(path)
    real = Path(os.path.realpath(path))
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except OSError as err:
        raise error(f"{path}: cannot write ({err.strerror or err})") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise error(
            f"{path}: is {_kind(st.st_mode)}; vah writes only regular files and will not replace it"
        )
    parent = real.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise error(f"{path}: cannot create its folder {parent} ({err.strerror or err})") from None
    if not parent.is_dir():
        raise error(f"{path}: its parent {parent} is not a folder")
    return real


def check_target(path: str | Path | None, error: type[VahError] = ConfigError) -> None:
    """Fail now, before any work, when ``path`` could not be written (see `atomic_path`)."""
    if path is not None:
        _target(path, error)


@contextlib.contextmanager
def atomic_path(
    path: str | Path, suffix: str = "", error: type[VahError] = ConfigError
) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed over ``path`` when the block ends
    without an exception, removed otherwise. ``suffix`` keeps writers that look at it happy."""
    real = _target(path, error)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{real.name}.", suffix=f".tmp{suffix}", dir=real.parent)
    except OSError as err:
        raise error(f"{path}: cannot write in {real.parent} ({err.strerror or err})") from None
    os.close(fd)
    try:
        try:
            mode = os.stat(real).st_mode & 0o7777  # an existing file keeps its permissions
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask  # mkstemp makes 0600; a written file is an ordinary one
        os.chmod(tmp, mode)
        yield Path(tmp)
        os.replace(tmp, real)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str, error: type[VahError] = ConfigError) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see `atomic_path`)."""
    with atomic_path(path, error=error) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(text)


def output_dir(path: str | Path, what: str = "--out", error: type[VahError] = ConfigError) -> Path:
    """``path`` as a folder to write into, created if missing; refused when it is a file."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise error(f"{what} {path}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise error(f"{what} {path}: cannot create the folder ({err.strerror or err})") from None
    return path
