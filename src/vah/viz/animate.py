"""Animations of a whole run: a GIF via Pillow, or an MP4 when ffmpeg is on PATH."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from PIL import Image

from vah.errors import ConfigError
from vah.files import atomic_path, check_target, limit
from vah.viz.render import (
    check_drawable,
    check_image_size,
    draw_dynamic,
    draw_static,
    frame_figure,
    header_title,
    legend_band_px,
)


def _frames(trace: dict, cell_px: int, step_every: int, legend: bool = True, **layers: bool):
    """Yield one RGB array per shown step, reusing one figure (a new one per frame is slow)."""
    fig, ax = frame_figure(
        trace,
        cell_px=cell_px,
        header_px=24,
        legend_px=legend_band_px(trace, cell_px) if legend else 0,
    )
    try:
        n = len(trace["steps"])
        shown = list(range(0, n, step_every))
        if shown[-1] != n - 1:
            shown.append(n - 1)  # always end on the final state
        # The grid, drop-offs and stations are drawn once; each frame swaps the rest.
        draw_static(ax, trace)
        dynamic: list = []
        for t in shown:
            for artist in dynamic:
                artist.remove()
            dynamic = draw_dynamic(ax, trace, t, **layers)
            header_title(fig, ax, 24)
            fig.canvas.draw()
            yield np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]  # the Agg canvas
    finally:
        plt.close(fig)


def animate(
    trace: dict,
    path: str | Path,
    *,
    fps: float = 4.0,
    cell_px: int = 16,
    step_every: int = 1,
    max_frames: int | None = None,
    **layers: bool,
) -> Path:
    """Write the whole run as ``.gif`` (Pillow) or ``.mp4`` (ffmpeg) and return the path.

    ``step_every`` keeps every k-th step (the last step is always kept); at most
    ``max_frames`` frames (default VAH_MAX_FRAMES, 1,000) are drawn; ``layers``
    passes ``paths``, ``sensing``, ``roles`` to `draw_frame` and ``legend`` (default on)
    draws every glyph's meaning in a band under the map.
    """
    check_drawable(trace)
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ConfigError(f"--out {path}: an animation is written as .gif or .mp4")
    # `not fps > 0` also refuses NaN, which passes `fps <= 0`
    if not (fps > 0 and math.isfinite(fps)) or fps > 1000 or step_every < 1 or cell_px < 2:
        raise ConfigError(
            f"animation needs 0 < fps <= 1000, step_every >= 1, cell_px >= 2 "
            f"(got {fps}, {step_every}, {cell_px})"
        )
    check_image_size(trace, cell_px)
    n = len(trace["steps"])
    frames = -(-n // step_every) + (1 if (n - 1) % step_every else 0)
    cap = max_frames if max_frames is not None else limit("frames")
    if frames > cap:
        raise ConfigError(
            f"the animation would have {frames:,} frames, over the limit of {cap:,}: keep every "
            f"{-(-n // cap)}-th step with --every, or raise --max-frames (VAH_MAX_FRAMES)"
        )
    check_target(path)
    ffmpeg = shutil.which("ffmpeg")
    if suffix == ".mp4" and ffmpeg is None:
        # Checked before drawing anything, so the user learns at once.
        raise ConfigError(
            f"--out {path}: writing .mp4 needs ffmpeg on PATH (not found); write a .gif instead"
        )
    with atomic_path(path, suffix) as tmp:
        if suffix == ".gif":
            images = [Image.fromarray(a) for a in _frames(trace, cell_px, step_every, **layers)]
            # An adaptive palette per frame keeps robot colours distinct after quantising.
            gif = [im.quantize(colors=128, method=Image.Quantize.MEDIANCUT) for im in images]
            gif[0].save(
                tmp,
                format="GIF",
                save_all=True,
                append_images=gif[1:],
                duration=int(round(1000 / fps)),
                loop=0,
                disposal=1,
            )
        else:
            _write_mp4(trace, tmp, ffmpeg, fps, cell_px, step_every, **layers)
    return path


def _write_mp4(
    trace: dict,
    tmp: Path,
    ffmpeg: str | None,
    fps: float,
    cell_px: int,
    step_every: int,
    **layers: bool,
) -> None:
    """Pipe raw RGB frames to ffmpeg (H.264, yuv420p so common players open it)."""
    import subprocess

    frames = _frames(trace, cell_px, step_every, **layers)
    first = next(frames)
    h, w = first.shape[:2]
    # yuv420p needs even sizes: pad by one pixel where needed.
    cmd = [
        ffmpeg or "ffmpeg",
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w}x{h}",
        "-r",
        str(fps),
        "-i",
        "-",
        "-vf",
        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        "-pix_fmt",
        "yuv420p",
        "-vcodec",
        "libx264",
        str(tmp),
    ]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdin is not None
    try:
        proc.stdin.write(first.tobytes())
        for a in frames:
            proc.stdin.write(a.tobytes())
        proc.stdin.close()
    except BrokenPipeError:
        pass  # ffmpeg died; its stderr says why below
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.wait() != 0:
        raise ConfigError(f"ffmpeg failed writing {tmp.name}: {err.strip()[:300]}")
