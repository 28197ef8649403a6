"""`vah render`, `vah animate`, `vah replay` (watching a run) and `vah export` (for other MAPF
tools): registered here."""

from __future__ import annotations

from pathlib import Path

import typer

from vah.cli.app import app
from vah.errors import ConfigError
from vah.trace import load_trace


@app.command()
def render(
    trace: Path = typer.Argument(..., help="A trace JSON written by `vah run --trace`."),
    at: str = typer.Option(
        ..., "--at", help="The time step to draw: 0 .. last step, 't_H' or 'end'."
    ),
    out: Path = typer.Option(..., "--out", "-o", help="The PNG to write."),
    cell_px: int = typer.Option(16, "--cell-px", help="Pixels per grid cell."),
    no_paths: bool = typer.Option(False, "--no-paths", help="Leave out the planned paths."),
    no_sensing: bool = typer.Option(False, "--no-sensing", help="Leave out the sensing squares."),
    no_legend: bool = typer.Option(
        False, "--no-legend", help="Leave out the legend band under the map."
    ),
) -> None:
    """Draw the warehouse at step T: shelves, stations, robots (ids), claimed cells, sensing, \
roles, plans, legend."""
    from vah.viz.render import legend_band_px, render_png  # matplotlib only when drawing

    data = load_trace(trace)
    t = _step(data, at, trace)
    render_png(
        data,
        t,
        out,
        cell_px=cell_px,
        paths=not no_paths,
        sensing=not no_sensing,
        legend_px=0 if no_legend else legend_band_px(data, cell_px),
    )
    typer.echo(f"wrote {out} (step {t} of {trace})")


def _step(data: dict, at: str, trace: Path) -> int:
    """--at as a step: an int, 't_H' (the injection step, like the paper's figure) or 'end'."""
    word = at.strip().lower()
    if word in ("t_h", "th"):
        if data.get("t_H") is None:
            raise ConfigError(f"--at t_H: {trace} has no claim (field 't_H' is null)")
        return int(data["t_H"])
    if word in ("end", "last"):
        return len(data.get("steps") or [None]) - 1
    try:
        return int(word)
    except ValueError:
        raise ConfigError(f"--at {at!r}: expected a step number, 't_H' or 'end'") from None


@app.command()
def animate(
    trace: Path = typer.Argument(..., help="A trace JSON written by `vah run --trace`."),
    out: Path = typer.Option(..., "--out", "-o", help="The .gif (or .mp4, needs ffmpeg) to write."),
    fps: float = typer.Option(4.0, "--fps", help="Frames (steps) per second."),
    every: int = typer.Option(1, "--every", help="Keep every k-th step (the last is always kept)."),
    cell_px: int = typer.Option(16, "--cell-px", help="Pixels per grid cell."),
    max_frames: int | None = typer.Option(
        None,
        "--max-frames",
        min=1,
        help="Refuse animations of more frames.  \\[default: 1000 or VAH_MAX_FRAMES]",
    ),
    no_legend: bool = typer.Option(
        False, "--no-legend", help="Leave out the legend band under the map."
    ),
) -> None:
    """Play the whole run as an animated GIF (or MP4 where ffmpeg exists), with a legend."""
    from vah.viz.animate import animate as _animate

    data = load_trace(trace)
    _animate(
        data,
        out,
        fps=fps,
        step_every=every,
        cell_px=cell_px,
        max_frames=max_frames,
        legend=not no_legend,
    )
    typer.echo(f"wrote {out} ({len(data['steps'])} steps of {trace})")


@app.command()
def replay(
    traces: list[Path] = typer.Argument(
        ..., help="One or more traces of the same scenario (shown side by side)."
    ),
    out: Path = typer.Option(..., "--out", "-o", help="The self-contained HTML file to write."),
) -> None:
    """Write one self-contained HTML replay: timeline, play/pause, layers, legend, event log, \
counters."""
    from vah.viz.replay import write_replay

    data = [load_trace(p) for p in traces]
    names = [f"{p.name} ({d.get('method', '?')})" for p, d in zip(traces, data, strict=True)]
    write_replay(data, out, names=names)
    typer.echo(f"wrote {out} ({len(data)} trace(s))")


@app.command()
def export(
    trace: Path = typer.Argument(
        ..., help="A trace JSON written by `vah run --trace`.", metavar="TRACE"
    ),
    fmt: str = typer.Option(
        "mapf-visualizer",
        "--format",
        "-f",
        help="mapf-visualizer (one t:(x,y),... line per step) or scen (a MovingAI scenario).",
    ),
    out: Path = typer.Option(
        ...,
        "--out",
        "-o",
        help="The file to write; the map goes beside it as .map.",
        metavar="PATH",
    ),
) -> None:
    """Write the run for other MAPF tools: Kei18's mapf-visualizer or a MovingAI .scen, with the \
.map beside it."""
    from vah.viz.export import export as _export

    files = _export(load_trace(trace), fmt, out)
    typer.echo(f"wrote {files[0]} ({fmt}) and {files[1]} (the map)")
