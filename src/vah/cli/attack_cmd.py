"""`vah attack`: the worst claim of at most k cells for one method."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console

from vah import api
from vah.cli.app import app, method_names, out_option, plugin_option, use_plugins, verifier_names
from vah.files import output_dir

console = Console(highlight=False, width=120)


def _cells(grid_w: int, cells) -> str:
    return " ".join(f"({c % grid_w},{c // grid_w})" for c in cells)


@app.command()
def attack(
    method: str = typer.Option(
        "vah", "--method", "-m", help=f"The method attacked: {method_names()}."
    ),
    robots: int = typer.Option(12, "--robots", "-n", help="Fleet size N."),
    seed: int = typer.Option(
        0, "--seed", "-s", help="The run's seed (t_H) and the search's random stream."
    ),
    cells: int = typer.Option(3, "--cells", "-k", help="k: claims of at most k cells."),
    budget: int = typer.Option(100, "--budget", "-b", help="Simulations the search may run."),
    layout: str | None = typer.Option(
        None,
        "--layout",
        help="A .map or .toml layout.  \\[default: the embedded 48 x 28 warehouse]",
    ),
    verifier: str = typer.Option(
        "deterministic", "--verifier", help=f"Verification module of VAH: {verifier_names()}."
    ),
    workers: int = typer.Option(
        1, "--workers", "-w", help="Processes evaluating claims (same result for any count)."
    ),
    out: Path = out_option(Path("out/attack"), "Folder for the worst claim's traces and replay."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a summary."),
    plugin: list[str] = plugin_option(),
) -> None:
    """Search the claim of at most k cells (on or near trusted paths) that maximises METHOD's
    excess D_m over Nominal within a fixed simulation budget; prints the worst claim and its
    excess and writes its replay (METHOD beside Nominal)."""
    from vah.experiments.attack import AttackConfig, replay_traces
    from vah.experiments.attack import attack as search

    use_plugins(plugin)
    cfg = AttackConfig(
        method=method,
        robots=robots,
        seed=seed,
        cells=cells,
        budget=budget,
        layout=layout,
        verifier=verifier,
        workers=workers,
    )
    output_dir(out)  # before the search: a bad --out fails at once
    res = search(cfg)
    traces = replay_traces(cfg, res.t_H, res.best.cells)
    for tr in traces:
        api.write_trace(tr, out / f"{tr['method']}.json")
    replay = out / "replay.html"
    api.write_replay(traces, replay)
    w = traces[0]["width"]
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "config": cfg.model_dump(),
                    "t_H": res.t_H,
                    "candidates": res.candidates,
                    "evaluated": res.evaluated,
                    "exhaustive": res.exhaustive,
                    "worst": {
                        "cells": [[c % w, c // w] for c in res.best.cells],
                        "excess": res.best.excess,
                        "status": res.best.status,
                    },
                    "top": [
                        {
                            "cells": [[c % w, c // w] for c in s.cells],
                            "excess": s.excess,
                            "status": s.status,
                        }
                        for s in res.top
                    ],
                    "replay": str(replay),
                },
                sort_keys=True,
            )
        )
        return
    how = "every claim (exhaustive)" if res.exhaustive else "random restarts + local search"
    console.print(
        f"attack on {method}: N = {robots}, seed {seed}, t_H = {res.t_H}, claims of at most "
        f"{cells} cell(s) among {res.candidates} on or near trusted paths"
    )
    console.print(f"  {res.evaluated} claim(s) simulated of a budget of {budget} ({how})")
    b = res.best
    excess = "-" if b.excess is None else str(b.excess)
    console.print(
        f"worst claim: {_cells(w, b.cells)}  D_m over Nominal = {excess}"
        + ("" if b.status == "ok" else f"  (the run did not finish: {b.status})")
    )
    console.print(
        "next worst: "
        + "; ".join(
            f"{_cells(w, s.cells)} D_m {'-' if s.excess is None else s.excess}" for s in res.top[1:]
        )
    )
    console.print(f"traces: {out}/<method>.json")
    console.print(f"replay: {replay} ({' and '.join(t['method'] for t in traces)} side by side)")
