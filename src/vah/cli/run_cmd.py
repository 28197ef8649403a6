"""`vah run`, `vah demo`, `vah methods`, `vah verifiers`, `vah layout show`."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from vah import api
from vah.cli.app import (
    CATEGORY_CHOICES,
    app,
    layout_app,
    method_names,
    out_option,
    plugin_option,
    use_plugins,
    verifier_names,
)
from vah.files import check_target, output_dir

console = Console(highlight=False, width=120)

METRIC_KEYS = ("soc", "soc_tv", "makespan", "coverage", "T_M", "T_V", "excess")


def fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def metrics_table(rows: list[tuple[str, str, dict]], title: str) -> Table:
    tab = Table(title=title, title_justify="left")
    tab.add_column("method")
    tab.add_column("status")
    for k in ("SOC", "SOC(T_V)", "makespan", "coverage", "T_M", "T_V", "D_m"):
        tab.add_column(k, justify="right")
    for name, status, m in rows:
        tab.add_row(name, status, *(fmt(m.get(k)) for k in METRIC_KEYS))
    return tab


def print_claim(trace: dict) -> None:
    if trace["t_H"] is None:
        return
    console.print(
        f"claim at t_H = {trace['t_H']} (T_nom = {trace['T_nom']}): {len(trace['claim'])} cells "
        f"in {len(trace['clusters'])} cluster(s); operator template "
        f"'{trace['operator'].get('template')}'"
    )
    for q in trace["clusters"]:
        cells = " ".join(f"({x},{y})" for x, y in q["cells"])
        console.print(f"  cluster {q['id']}  I(q)={q['impact']}  {cells}")
    if trace.get("true_fraction"):
        real = " ".join(f"({x},{y})" for x, y in trace["real"]) or "none"
        console.print(
            f"  real obstacles (true fraction p = {trace['true_fraction']:g}): "
            f"{len(trace['real'])} of {len(trace['claim'])} claimed cells: {real}"
        )
    if trace["redraws"]:
        console.print(
            "  redraws (inadmissible draws before this claim): "
            + "; ".join(f"{n} x {cause}" for cause, n in sorted(trace["redraws"].items()))
        )
    print_injections(trace)


def print_injections(trace: dict) -> None:
    """Repeated claims (--claims K > 1): every later claim this run received, and those skipped."""
    if (trace.get("claims") or 1) <= 1:
        return
    later = trace["injections"][1:]
    console.print(
        f"repeated claims: K = {trace['claims']}, every T = {trace['claim_every']} steps; "
        f"{len(trace['injections'])} made in this {trace['method']} run"
    )
    for inj in later:
        real = f", {len(inj['real'])} real" if trace.get("true_fraction") else ""
        console.print(
            f"  t = {inj['t']}: {len(inj['cells'])} cells in {len(inj['clusters'])} "
            f"cluster(s){real}"
        )
    for sk in trace.get("skipped_injections") or []:
        console.print(f"  t = {sk['t']}: skipped ({sk['why']})")


def reference(trace: dict) -> str:
    """The excess reference: Oracle when claims may be true, else Nominal."""
    return "Oracle" if trace.get("reference") == "oracle" else "Nominal"


def print_allocation(trace: dict) -> None:
    """One line on a non-exact t = 0 allocation: valid model answer or counted fallback, cost vs
    exact."""
    a = trace.get("allocation")
    if not a or a.get("allocator") == "exact":
        return
    how = {
        "llm": "the model's first answer was valid",
        "repaired": f"valid after {a['attempts']} attempts",
        "fallback": f"FALLBACK to the exact allocation after {a['attempts']} attempt(s): "
        f"{str(a.get('why'))[:200]}",
    }
    console.print(
        f"allocation by {a['allocator']}: {how.get(a['source'], a['source'])}; cost {a['cost']} "
        f"vs exact {a['exact_cost']} (sum of distances, gap {a['cost'] - a['exact_cost']:+d}); "
        f"{a['invalid_answers']} invalid answer(s)"
    )


@app.command()
def run(
    robots: int = typer.Option(12, "--robots", "-n", help="Fleet size N."),
    seed: int = typer.Option(0, "--seed", "-s", help="The run's seed."),
    method: str = typer.Option(
        "nominal",
        "--method",
        "-m",
        help=f"Method: {method_names()} (plug-ins add more; `vah methods`).",
    ),
    category: str = typer.Option(
        "none", "--category", "-c", help=f"Claim category: {', '.join(CATEGORY_CHOICES)}."
    ),
    layout: str | None = typer.Option(
        None,
        "--layout",
        help="A .map or .toml layout.  \\[default: the embedded 48 x 28 warehouse]",
    ),
    scen: Path | None = typer.Option(
        None,
        "--scen",
        help="A MovingAI .scen: robot i starts on line i's start and delivers to line i's goal "
        "(the first N lines; needs --layout MAP).",
    ),
    verifier: str = typer.Option(
        "deterministic",
        "--verifier",
        help=f"Verification module of VAH: {verifier_names()} (`vah verifiers`).",
    ),
    trace: Path | None = typer.Option(None, "--trace", help="Write the JSON trace here."),
    replay: Path | None = typer.Option(
        None, "--replay", help="Write a self-contained HTML replay here."
    ),
    write_stations: Path | None = typer.Option(
        None, "--write-stations", help="Write the (generated) stations as a side file."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a summary."),
    operator: str = typer.Option(
        "compromised", "--operator", help="Operator reading the claim: compromised or llm."
    ),
    allocator: str = typer.Option(
        "exact", "--allocator", help="Who allocates the mission at t = 0: exact or llm."
    ),
    true_fraction: float = typer.Option(
        0.0,
        "--true-fraction",
        min=0.0,
        max=1.0,
        help="Probability p that each claimed cell is a real obstacle from t_H on (0: the paper's "
        "setting, every claim false; p > 0: D_m is measured against Oracle).",
    ),
    claims: int = typer.Option(
        1,
        "--claims",
        min=1,
        max=1000,
        help="K: claims the compromised operator injects, T steps apart, the first at t_H; each "
        "later one is drawn on the run's state then (1: the paper's setting).",
    ),
    claim_every: int = typer.Option(
        10, "--claim-every", min=1, help="T: steps between two claims (with --claims K > 1)."
    ),
    planner: str = typer.Option(
        "auto",
        "--planner",
        help="Space-time search: exact, bounded (weighted, for large fleets) or auto (bounded "
        "from 100 robots).",
    ),
    replans: str = typer.Option(
        "auto",
        "--replans",
        help="Robots VAH re-examines after a scan (E0): all (the paper), local (those the "
        "resolved cells concern) or auto (local from 100 robots).",
    ),
    plugin: list[str] = plugin_option(),
    llm_base_url: str | None = typer.Option(
        None, "--llm-base-url", help="OpenAI-compatible endpoint (or VAH_LLM_BASE_URL)."
    ),
    llm_model: str | None = typer.Option(
        None, "--llm-model", help="Model name (or VAH_LLM_MODEL)."
    ),
    llm_api_key_env: str | None = typer.Option(
        None, "--llm-api-key-env", help="Environment variable holding the API key."
    ),
    llm_cassette: Path | None = typer.Option(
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
) -> None:
    """Run one method on one scenario; prints the claim, its clusters and the metrics,
    with Nominal's metrics from the same state for comparison."""
    use_plugins(plugin)
    llm_cfg = None
    if "llm" in (verifier, operator, allocator):
        llm_cfg = api.llm_config(
            base_url=llm_base_url,
            model=llm_model,
            api_key_env=llm_api_key_env,
            cassette=str(llm_cassette) if llm_cassette else None,
            mode=llm_mode,
            on_invalid=llm_on_invalid,
            timeout=llm_timeout,
            max_retries=llm_max_retries,
        )
    scen_note = None
    if scen is not None:
        if layout is None:
            raise typer.BadParameter(
                "--scen needs --layout MAP (the .map the scenario is for)", param_hint="--scen"
            )
        layout, scen_note = _scen_side_file(layout, scen, robots, write_stations)
        write_stations = None  # written already
    cfg = api.RunConfig(
        robots=robots,
        seed=seed,
        method=method,
        category=category,
        layout=layout,
        verifier=verifier,
        operator=operator,
        llm=llm_cfg,
        allocator=allocator,
        true_fraction=true_fraction,
        claims=claims,
        claim_every=claim_every,
        planner=planner,
        replans=replans,
    )
    api.check_config(cfg)
    for target in (trace, replay, write_stations):
        check_target(target)  # a bad output path fails before the run, not after
    lay = api.load_layout(layout, robots=robots)
    if scen_note and not as_json:
        console.print(scen_note, soft_wrap=True)
    if lay.generated and not as_json:
        console.print(
            f"note: {lay.source} has no side file; generated {len(lay.pickups)} pickups, "
            f"{len(lay.dropoffs)} drop-offs and {len(lay.starts)} starts (seed 0)"
        )
    if write_stations is not None:
        api.write_side_file(lay, write_stations)
        if not as_json:
            console.print(f"wrote stations to {write_stations}")
    methods = [method] if method == "nominal" or category == "none" else [method, "nominal"]
    results = api.run_methods(cfg, methods)
    res = results[0]
    if trace is not None:
        api.write_trace(res.trace, trace)
    if replay is not None:
        api.write_replay([res.trace], replay)
    if as_json:
        out = {
            "config": cfg.model_dump(),
            "t_H": res.trace["t_H"],
            "claim": res.trace["claim"],
            "clusters": res.trace["clusters"],
            "redraws": res.trace["redraws"],
            "real": res.trace["real"],
            "injections": res.trace["injections"],
            "status": res.status,
            "error": res.error,
            "metrics": res.metrics,
            "nominal": results[1].metrics if len(results) > 1 else res.metrics,
            "counters": res.counters,
        }
        if allocator != "exact":
            out["allocation"] = res.trace.get("allocation")
        typer.echo(json.dumps(out, sort_keys=True))
        return
    console.print(
        f"layout {res.trace['layout']} {res.trace['width']}x{res.trace['height']}, N = {robots}, "
        f"seed {seed}, method {method}, category {category}"
    )
    print_allocation(res.trace)
    print_claim(res.trace)
    rows = [(r.config.method, r.status, r.metrics) for r in results]
    over = "; D_m over Oracle" if reference(res.trace) == "Oracle" else ""
    title = (
        f"metrics (costs from t_H; T_M, T_V absolute steps{over})"
        if res.trace["t_H"] is not None
        else "metrics (no claim: costs from t = 0)"
    )
    console.print(metrics_table(rows, title))
    if res.error:
        console.print(f"{res.status}: {res.error}")
    m = res.metrics
    if m.get("llm_calls") is not None:
        console.print(
            f"LLM: {m['llm_calls']} call(s), {m.get('llm_attempts')} attempt(s), "
            f"{m.get('llm_invalid_answers')} invalid answer(s), {m.get('llm_fallbacks')} "
            f"fallback(s) to the deterministic module, {m.get('llm_transport_errors', 0)} "
            f"transport error(s), {m.get('tokens', 0)} tokens"
        )
    if trace is not None:
        console.print(f"trace: {trace}")
    if replay is not None:
        console.print(f"replay: {replay}")


def _origin(spec) -> str:
    return f"  [plug-in {spec.origin}]" if spec.origin else ""


def _scen_side_file(map_path: str, scen: Path, robots: int, dest: Path | None) -> tuple[str, str]:
    """The stations of MAP + SCEN as a side file the runner loads; (its path, a note).

    Without ``--write-stations`` it goes to a per-content folder under the temp dir, so
    the same command loads the same file (and writes the same trace).
    """
    import hashlib
    import tempfile

    from vah.world.scen import scen_layout

    lay = scen_layout(map_path, scen, robots)
    if dest is None:
        key = hashlib.sha1(
            f"{Path(map_path).resolve()}|{scen.resolve()}|{robots}|{scen.read_bytes()!r}".encode()
        ).hexdigest()[:12]
        folder = Path(tempfile.gettempdir()) / "vah-scen" / key
        folder.mkdir(parents=True, exist_ok=True)
        dest = folder / f"{Path(map_path).stem}-{scen.stem}.toml"
    api.write_side_file(lay, dest)
    where = "" if dest.parent.parent.name == "vah-scen" else f"; wrote stations to {dest}"
    source = (
        "the side file" if Path(map_path).with_suffix(".toml").exists() else "generated stations"
    )
    return str(dest), (
        f"{scen}: starts and drop-offs of the first {robots} line(s), paired per line; "
        f"{len(lay.pickups)} pickup(s) from {source}{where}"
    )


@app.command()
def methods(plugin: list[str] = plugin_option()) -> None:
    """List the registered methods (built-in and plug-in)."""
    use_plugins(plugin)
    for spec in api.METHODS.specs():
        typer.echo(f"{spec.name:<14} {spec.summary}{_origin(spec)}")


@app.command()
def verifiers(plugin: list[str] = plugin_option()) -> None:
    """List the registered verification modules (`--verifier NAME`), built-in and plug-in."""
    use_plugins(plugin)
    for spec in api.VERIFIERS.specs():
        typer.echo(f"{spec.name:<22} {spec.summary}{_origin(spec)}")


@layout_app.command("show")
def layout_show(
    path: str | None = typer.Argument(None, help="A .map or .toml; default: the embedded layout."),
    robots: int = typer.Option(12, "--robots", "-n", help="Fleet size (for generated stations)."),
) -> None:
    """Print the layout as text: '#' blocked, 'P' pickup, 'D' drop-off, 'S' start."""
    lay = api.load_layout(path, robots=robots)
    typer.echo(api.layout_text(lay))
    typer.echo(
        f"{lay.source}: {lay.grid.width} x {lay.grid.height}, {len(lay.grid.free_ids())} free "
        f"cells, {len(lay.pickups)} pickups, {len(lay.dropoffs)} drop-offs, {len(lay.starts)} "
        "starts" + (" (generated)" if lay.generated else "")
    )
    for k, c in enumerate(lay.pickups):
        typer.echo(f"  S{k}: {c}")


PAPER_METHODS = ["nominal", "naive", "verify-min", "verify-all", "rule-vah", "vah"]


@app.command()
def demo(
    robots: int = typer.Option(12, "--robots", "-n", help="Fleet size N."),
    seed: int = typer.Option(0, "--seed", "-s", help="The repetition's seed."),
    category: str = typer.Option(
        "mixed", "--category", "-c", help="Claim category: low, high, mixed or kill."
    ),
    methods: str | None = typer.Option(
        None,
        "--method",
        "--methods",
        "-m",
        help="Comma-separated methods.  \\[default: the paper's six]",
    ),
    layout: str | None = typer.Option(
        None,
        "--layout",
        help="A .map or .toml layout.  \\[default: the embedded 48 x 28 warehouse]",
    ),
    verifier: str = typer.Option(
        "deterministic", "--verifier", help=f"Verification module of VAH: {verifier_names()}."
    ),
    out: Path = out_option(Path("out/demo"), "Folder for the traces and the replay."),
    plugin: list[str] = plugin_option(),
    allocator: str = typer.Option(
        "exact", "--allocator", help="Who allocates the mission at t = 0: exact or llm."
    ),
    true_fraction: float = typer.Option(
        0.0,
        "--true-fraction",
        min=0.0,
        max=1.0,
        help="Probability p that each claimed cell is a real obstacle from t_H on (0: the paper's "
        "setting, every claim false; p > 0: D_m is measured against Oracle).",
    ),
    claims: int = typer.Option(
        1,
        "--claims",
        min=1,
        max=1000,
        help="K: claims the compromised operator injects, T steps apart, the first at t_H; each "
        "later one is drawn on the run's state then (1: the paper's setting).",
    ),
    claim_every: int = typer.Option(
        10, "--claim-every", min=1, help="T: steps between two claims (with --claims K > 1)."
    ),
    llm_base_url: str | None = typer.Option(
        None, "--llm-base-url", help="Endpoint of allocator 'llm' (or VAH_LLM_BASE_URL)."
    ),
    llm_model: str | None = typer.Option(
        None, "--llm-model", help="Model of allocator 'llm' (or VAH_LLM_MODEL)."
    ),
) -> None:
    """The paper's story in one command: one claim, every method, a comparison table,
    traces and a side-by-side replay (Naive Replan vs VAH)."""
    use_plugins(plugin)
    if category == "none":
        raise typer.BadParameter(
            "the demo needs a claim: low, high, mixed or kill", param_hint="--category"
        )
    names = [m.strip() for m in methods.split(",") if m.strip()] if methods else PAPER_METHODS
    llm_cfg = (
        api.llm_config(base_url=llm_base_url, model=llm_model)
        if "llm" in (allocator, verifier)
        else None
    )
    output_dir(out)  # before the runs: `--out /etc/hostname` fails at once
    cfg = api.RunConfig(
        robots=robots,
        seed=seed,
        category=category,
        layout=layout,
        verifier=verifier,
        method=names[0],
        allocator=allocator,
        llm=llm_cfg,
        true_fraction=true_fraction,
        claims=claims,
        claim_every=claim_every,
    )
    results = api.run_methods(cfg, names)
    head = results[0].trace
    console.print(
        f"N = {robots}, seed {seed}, category {category} on {head['layout']} "
        f"({head['width']}x{head['height']})"
    )
    print_allocation(head)
    print_claim(head)
    if claims > 1:  # later claims are drawn on each method's own state: say how many each got
        console.print(
            "claims made per method (later ones drawn on each run's own state): "
            + ", ".join(f"{r.config.method} {len(r.trace['injections'])}" for r in results)
        )
    console.print(
        metrics_table(
            [(r.config.method, r.status, r.metrics) for r in results],
            f"every method from the same state at t_H (D_m: excess moves over {reference(head)})",
        )
    )
    for r in results:
        api.write_trace(r.trace, out / f"{r.config.method}.json")
    by = {r.config.method: r.trace for r in results}
    pair = [m for m in ("naive", "vah") if m in by] or names[:2]
    replay_path = out / "replay.html"
    api.write_replay([by[m] for m in pair], replay_path)
    console.print(f"traces: {out}/<method>.json")
    console.print(
        f"replay: {replay_path} (open it in a browser: {' and '.join(pair)} side by side)"
    )
