"""Reading and writing trace files; a write never leaves a half-written file."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from vah.errors import TraceError

REQUIRED = ("format", "version", "width", "height", "blocked", "pickups", "dropoffs", "robots",
            "method", "seed", "t_H", "claim", "steps", "metrics")


def dumps(trace: dict) -> str:
    return json.dumps(trace, separators=(",", ":"), sort_keys=True)


def write_text_atomic(path: str | Path, text: str) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a written file is an ordinary one
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_trace(trace: dict, path: str | Path) -> None:
    write_text_atomic(path, dumps(trace) + "\n")


def load_trace(path: str | Path) -> dict:
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise TraceError(f"{path}: cannot read trace ({err.strerror or err})") from None
    except json.JSONDecodeError as err:
        raise TraceError(f"{path}: not JSON ({err.msg} at line {err.lineno})") from None
    if not isinstance(data, dict) or data.get("format") != "vah-trace":
        raise TraceError(f"{path}: not a vah trace (field 'format' must be 'vah-trace')")
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise TraceError(f"{path}: trace lacks field(s) {missing}")
    return data
