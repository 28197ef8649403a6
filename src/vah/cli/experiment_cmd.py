"""`vah experiment` (the paper's sweep) and `vah report` (its tables and figures): registered here.

`vah experiment` merges, later winning: the model defaults, ``--preset``,
``--config FILE.toml`` and the flags given explicitly on the command line.
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from vah.cli.app import app, method_names, plugin_option, use_plugins, verifier_names
from vah.errors import ConfigError
from vah.files import output_dir

console = Console(highlight=False, stderr=True)


def _ints(text: str | None, name: str) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ConfigError(f"--{name}: expected comma-separated integers, got {text!r}") from None


def _floats(text: str | None, name: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ConfigError(f"--{name}: expected comma-separated numbers, got {text!r}") from None


def _names(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(x.strip() for x in text.split(",") if x.strip())


@app.command()
def experiment(
    robots: str | None = typer.Option(
        None, "--robots", "-n", help="Comma-separated team sizes.  \\[default: 3,6,9,12]"
    ),
    categories: str | None = typer.Option(
        None,
        "--category",
        "--categories",
        "-c",
        help="Comma-separated claim categories: low, high, mixed, kill.  \\[default: "
        "low,high,mixed,kill]",
    ),
    methods: str | None = typer.Option(
        None,
        "--method",
        "--methods",
        "-m",
        help=f"Comma-separated methods: {method_names()} (plug-ins add more).  \\[default: the "
        "paper's six]",
    ),
    reps: int | None = typer.Option(
        None, "--reps", help="Successful repetitions M per (N, category).  \\[default: 15]"
    ),
    seed: int | None = typer.Option(None, "--seed", "-s", help="Base seed.  \\[default: 0]"),
    out: Path = typer.Option(
        Path("results"),
        "--out",
        "-o",
        help="Results directory (SQLite store, config, report).",
        metavar="PATH",
    ),
    workers: int | None = typer.Option(
        None, "--workers", help="Local worker processes.  \\[default: the CPU count]"
    ),
    resume: bool = typer.Option(
        False, "--resume", help="Continue the sweep stored in --out; skip what is done."
    ),
    preset: str | None = typer.Option(None, "--preset", help="A named preset: paper."),
    plugin: list[str] = plugin_option(),
    config: Path | None = typer.Option(None, "--config", help="A TOML configuration file."),
    dask_scheduler: str | None = typer.Option(
        None, "--dask-scheduler", help="Run on a dask.distributed scheduler at ADDRESS."
    ),
    dask_timeout: float | None = typer.Option(
        None, "--dask-timeout", help="Seconds to wait for the scheduler.  \\[default: 30]"
    ),
    llm_concurrency: int | None = typer.Option(
        None, "--llm-concurrency", help="K threads: K LLM requests in flight."
    ),
    layout: str | None = typer.Option(
        None,
        "--layout",
        help="A .map or .toml layout.  \\[default: the embedded 48 x 28 warehouse]",
    ),
    verifier: str | None = typer.Option(
        None,
        "--verifier",
        help=f"Verification module of VAH: {verifier_names()}.  \\[default: deterministic]",
    ),
    operator: str | None = typer.Option(
        None,
        "--operator",
        help="Operator reading the claim: compromised or llm.  \\[default: compromised]",
    ),
    allocator: str | None = typer.Option(
        None,
        "--allocator",
        help="Who allocates the mission at t = 0: exact or llm.  \\[default: exact]",
    ),
    llm_base_url: str | None = typer.Option(
        None, "--llm-base-url", help="OpenAI-compatible endpoint (or VAH_LLM_BASE_URL)."
    ),
    llm_model: str | None = typer.Option(
        None, "--llm-model", help="Model name (or VAH_LLM_MODEL)."
    ),
    llm_api_key_env: str | None = typer.Option(
        None, "--llm-api-key-env", help="Environment variable holding the API key."
    ),
    llm_cassette: str | None = typer.Option(
        None, "--llm-cassette", help="JSONL cassette for record / replay."
    ),
    llm_mode: str | None = typer.Option(
        None, "--llm-mode", help="live, record or replay.  \\[default: live]"
    ),
    llm_on_invalid: str | None = typer.Option(
        None, "--llm-on-invalid", help="fallback or fail.  \\[default: fallback]"
    ),
    llm_timeout: float | None = typer.Option(
        None, "--llm-timeout", help="Seconds to wait for one LLM answer.  \\[default: 120]"
    ),
    llm_max_retries: int | None = typer.Option(
        None, "--llm-max-retries", help="Transport retries per LLM request.  \\[default: 2]"
    ),
    true_fraction: str | None = typer.Option(
        None,
        "--true-fraction",
        help="Sweep axis: comma-separated probabilities p that each claimed cell is a real "
        "obstacle (0..1; p > 0: D_m and CCR against Oracle).  \\[default: 0, the paper's "
        "setting]",
        metavar="P[,P...]",
    ),
    attack_cells: str | None = typer.Option(
        None,
        "--attack",
        help="After the sweep, the worst claim of at most K cells (comma-separated: several K) "
        "for every N and method (`vah attack`); the report shows each method's worst-case "
        "D_m beside its average.  \\[default: none]",
        metavar="K[,K...]",
    ),
    attack_budget: int | None = typer.Option(
        None, "--attack-budget", help="Simulations per attack.  \\[default: 100]"
    ),
    attack_robots: str | None = typer.Option(
        None,
        "--attack-robots",
        help="Comma-separated team sizes to attack.  \\[default: every N of the sweep]",
    ),
    claims: str | None = typer.Option(
        None,
        "--claims",
        help="Sweep axis: comma-separated K, claims per run, T steps apart (repeated claims; each "
        "later one drawn on the run's state).  \\[default: 1, the paper's setting]",
        metavar="K[,K...]",
    ),
    claim_every: str | None = typer.Option(
        None,
        "--claim-every",
        help="Sweep axis: comma-separated T, steps between two claims (with K > 1).  \\[default: "
        "10]",
        metavar="T[,T...]",
    ),
    no_progress: bool = typer.Option(False, "--no-progress", help="No progress bar."),
    no_report: bool = typer.Option(
        False, "--no-report", help="Do not write the report at the end."
    ),
) -> None:
    """Run the paper's sweep: M successful repetitions per (N, category), every method on one shared
    t_H and claim per repetition, each committed to DIR/results.sqlite as it finishes; then the \
report."""
    from vah.experiments import build_config, load_toml, presets, run_sweep
    from vah.report import write_report

    keys = use_plugins(plugin)
    layers: list[dict] = []
    if preset is not None:
        table = presets()
        if preset not in table:
            raise ConfigError(
                f"--preset: unknown preset {preset!r}; choose from {', '.join(table)}"
            )
        layers.append(table[preset])
    if config is not None:
        layers.append(load_toml(config))
    layers.append(
        {
            "robots": _ints(robots, "robots"),
            "categories": _names(categories),
            "methods": _names(methods),
            "reps": reps,
            "seed": seed,
            "workers": workers,
            "dask_scheduler": dask_scheduler,
            "dask_timeout": dask_timeout,
            "llm_concurrency": llm_concurrency,
            "layout": layout,
            "verifier": verifier,
            "operator": operator,
            "allocator": allocator,
            "true_fraction": _floats(true_fraction, "true-fraction"),
            "claims": _ints(claims, "claims"),
            "claim_every": _ints(claim_every, "claim-every"),
            "attack_cells": _ints(attack_cells, "attack"),
            "attack_budget": attack_budget,
            "attack_robots": _ints(attack_robots, "attack-robots"),
            "llm_base_url": llm_base_url,
            "llm_model": llm_model,
            "llm_api_key_env": llm_api_key_env,
            "llm_cassette": llm_cassette,
            "llm_mode": llm_mode,
            "llm_on_invalid": llm_on_invalid,
            "llm_timeout": llm_timeout,
            "llm_max_retries": llm_max_retries,
            "progress": False if no_progress else None,
            "plugins": tuple(keys) if keys else None,
        }
    )
    cfg = build_config(*layers)
    cfg.check()
    output_dir(out)  # a file given as --out fails before the sweep line is printed
    ms = cfg.resolved_methods()
    if cfg.methods is None:
        from vah.experiments import PAPER_METHODS

        missing = [m for m in PAPER_METHODS if m not in ms]
        if missing:
            console.print(f"note: not registered, left out: {', '.join(missing)}")
    where = (
        f"dask scheduler {cfg.dask_scheduler}"
        if cfg.dask_scheduler
        else (
            f"{cfg.llm_concurrency} threads"
            if cfg.llm_concurrency
            else f"{cfg.workers} local worker(s)"
        )
    )
    from vah.experiments.config import DEFAULT_SETTING, setting_label

    sets = cfg.settings()
    axes = (
        ""
        if sets == [DEFAULT_SETTING]
        else f" x {len(sets)} setting(s) ({'; '.join(map(setting_label, sets))})"
    )
    console.print(
        f"sweep: N = {', '.join(map(str, cfg.robots))} x {', '.join(cfg.categories)} x {cfg.reps} "
        f"reps{axes}, methods {', '.join(ms)}; seed {cfg.seed}; {where}; out {out}"
    )
    s = run_sweep(cfg, out, resume=resume, console=console)
    for n in s.notes:
        console.print(n)
    console.print(
        f"{s.done} repetition(s) run ({s.failed} with failures), {s.skipped} already stored, "
        f"{s.wall:.1f} s"
    )
    if not no_report:
        files = write_report(out)
        typer.echo(f"report: {files['report.md']}")


@app.command()
def report(
    directory: Path = typer.Argument(
        ..., help="A results directory written by `vah experiment`.", metavar="DIR"
    ),
    no_figures: bool = typer.Option(False, "--no-figures", help="Tables only."),
) -> None:
    """Write ccr.csv, coverage.csv, summary.csv, report.md and the figures of a results \
directory."""
    from vah.report import write_report

    files = write_report(directory, figures_too=not no_figures)
    for name in sorted(files):
        typer.echo(f"{name}: {files[name]}")
