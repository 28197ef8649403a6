"""The sweep: every (N, category, repetition) of a config, committed one by one.

``run_sweep(cfg, out)`` plans the jobs (skipping what the store already holds
when resuming), hands them to an executor, and commits each repetition to the
store the moment it finishes. The configuration is written beside the
results as ``config.toml`` (and every invocation's is kept in the store).
"""

from __future__ import annotations

import functools
import json
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

import vah
from vah.errors import ExperimentError
from vah.experiments.config import (
    AXIS_FIELDS,
    GRID_FIELDS,
    PAPER_CATEGORIES,
    ExperimentConfig,
    dump_toml,
    normal_axes,
)
from vah.experiments.executors import execute
from vah.experiments.store import ResultsStore
from vah.experiments.worker import Job, RepResult
from vah.files import output_dir, write_text_atomic

CONFIG_NAME = "config.toml"
#: run statuses that count as a failed run in the progress bar and the report
FAILED_STATUSES = frozenset({"failed", "timeout", "error"})


@functools.cache
def code_version() -> str:
    """The package version plus the git commit of the source tree when there is one."""
    here = Path(vah.__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        if out.returncode == 0 and out.stdout.strip():
            return f"{vah.__version__}+g{out.stdout.strip()}"
    except (OSError, subprocess.SubprocessError):
        pass
    return vah.__version__


@dataclass
class SweepSummary:
    """What one invocation did."""

    out: Path
    planned: int  # repetitions handed to the executor
    skipped: int  # repetitions already complete in the store (resume)
    done: int = 0
    failed: int = 0  # repetitions without a successful injection, or with a failed run
    wall: float = 0.0
    methods: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)


def run_fields(cfg: ExperimentConfig) -> tuple[tuple[str, Any], ...]:
    """The RunConfig fields a sweep fixes for every run (the axes p, K, T come with each Job's
    setting)."""
    return (
        ("layout", cfg.layout),
        ("rho", cfg.rho),
        ("verifier", cfg.verifier),
        ("operator", cfg.operator),
        ("max_steps", cfg.max_steps),
        ("record_plans", False),
        ("station_seed", cfg.station_seed),
        ("llm", cfg.llm_config()),
        ("allocator", cfg.allocator),
    )


def allocation_meta_key(n: int) -> str:
    """The store's meta key of the pinned allocation of team size ``n``."""
    return f"allocation:{n}"


def pin_allocations(cfg: ExperimentConfig, store: ResultsStore) -> dict[int, Any]:
    """A non-exact allocator is asked once per N, in this process; its record is stored and pinned
    in every job, so all workers run the same allocation (SPEC.md: one allocation per (layout, N)).
    A resumed sweep reuses the stored record instead of asking again."""
    if cfg.allocator == "exact":
        return {}
    from vah.claims.allocation import AllocationRecord, make_allocator
    from vah.runner.scenario import get_layout

    pins: dict[int, Any] = {}
    allocator = None
    for n in sorted(cfg.robots):
        stored = store.meta(allocation_meta_key(n))
        if stored is not None:
            pins[n] = AllocationRecord.model_validate_json(stored)
            continue
        allocator = allocator or make_allocator(cfg.allocator, cfg.llm_config())
        rec = allocator.allocate(get_layout(cfg.layout, n, cfg.station_seed), n).record
        store.set_meta(allocation_meta_key(n), rec.model_dump_json())
        pins[n] = rec
    return pins


def plan_jobs(
    cfg: ExperimentConfig,
    done: dict[tuple[int, str, int, float, int, int], set[str]],
    pins: dict[int, Any] | None = None,
) -> tuple[list[Job], int]:
    """The jobs still to run (only the missing methods of a partly stored repetition) and the skip
    count."""
    methods = cfg.resolved_methods()
    base = run_fields(cfg)
    jobs, skipped = [], 0
    # largest teams first: the slowest jobs start early, which evens out the pool's tail
    for n in sorted(cfg.robots, reverse=True):
        fields = base + ((("allocation", pins[n]),) if pins and n in pins else ())
        for setting in cfg.settings():
            for cat in cfg.categories:
                for rep in range(cfg.reps):
                    have = done.get((n, cat, rep, *setting), set())
                    missing = tuple(m for m in methods if m not in have) if "*" not in have else ()
                    if not missing:
                        skipped += 1
                        continue
                    jobs.append(
                        Job(
                            n,
                            cat,
                            rep,
                            cfg.seed,
                            missing,
                            fields,
                            cfg.max_attempts,
                            cfg.plugins,
                            setting,
                        )
                    )
    return jobs, skipped


def _merge_identity(old: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """Check that only the grid differs; the stored identity becomes the union of both grids."""
    # stores written before plug-ins / the allocator field
    old = {
        "plugins": [],
        "allocator": "exact",
        **old,
    }
    old, new = normal_axes(old), normal_axes(new)
    diff = [
        k for k in sorted(set(old) | set(new)) if k not in GRID_FIELDS and old.get(k) != new.get(k)
    ]
    if diff:
        k = diff[0]
        raise ExperimentError(
            f"--resume: {k} = {new.get(k)!r} but the stored results used {k} = {old.get(k)!r}; "
            "use the same settings or another --out"
        )
    merged = dict(new)
    merged["robots"] = sorted(set(old["robots"]) | set(new["robots"]))
    merged["categories"] = [
        c for c in PAPER_CATEGORIES if c in set(old["categories"]) | set(new["categories"])
    ]
    merged["methods"] = list(dict.fromkeys([*old["methods"], *new["methods"]]))
    merged["reps"] = max(old["reps"], new["reps"])
    # an axis grows like the grid: the union of both, in first-seen order (T only where K > 1 was
    # run)
    defaults: dict[str, list[Any]] = {"true_fraction": [0.0], "claims": [1], "claim_every": []}
    for k in AXIS_FIELDS:
        merged[k] = list(dict.fromkeys([*old.get(k, defaults[k]), *new.get(k, defaults[k])]))
    if not merged["claim_every"]:
        del merged["claim_every"]
    return normal_axes(merged)


def _write_atomic(path: Path, text: str) -> None:
    write_text_atomic(path, text, ExperimentError)


def _is_failed(r: RepResult) -> bool:
    return r.status != "ok" or any(row["status"] in FAILED_STATUSES for row in r.runs)


def run_sweep(
    cfg: ExperimentConfig, out: str | Path, resume: bool = False, console: Console | None = None
) -> SweepSummary:
    """Run (or resume) a sweep into ``out``; each finished repetition is committed at once."""
    out = Path(out)
    console = console or Console(stderr=True, highlight=False)
    from vah.registry import load_plugins

    load_plugins(cfg.plugins)
    cfg.check()
    output_dir(out, "--out", ExperimentError)
    identity = cfg.identity()
    t0 = time.perf_counter()
    if resume and not ResultsStore.exists(out):
        # not refused: a sweep killed before its first commit is resumed the same way
        console.print(f"note: --resume: {out} holds no stored sweep yet; starting a new one")
    with ResultsStore(out) as store:
        stored = store.meta("identity")
        if stored is not None and not resume and store.count("repetitions") > 0:
            raise ExperimentError(
                f"{out} already holds results; pass --resume to continue them, or another --out"
            )
        if stored is not None and resume:
            identity = _merge_identity(store.meta_json("identity") or {}, identity)
        store.set_meta("identity", json.dumps(identity, sort_keys=True))
        store.record_sweep(cfg.model_dump(mode="json"), code_version())
        axes = {k: tuple(identity[k]) for k in AXIS_FIELDS if k in identity}
        _write_atomic(
            out / CONFIG_NAME,
            dump_toml(
                cfg.model_copy(
                    update={
                        "methods": tuple(identity["methods"]),
                        "robots": tuple(identity["robots"]),
                        "categories": tuple(identity["categories"]),
                        "reps": identity["reps"],
                        **axes,
                    }
                )
            ),
        )
        jobs, skipped = plan_jobs(cfg, store.done(), pin_allocations(cfg, store))
        summary = SweepSummary(out, len(jobs), skipped, methods=cfg.resolved_methods())
        if resume and skipped:
            summary.notes.append(f"resumed: {skipped} repetition(s) already stored")
        version = code_version()
        results = execute(
            jobs, cfg.workers, cfg.dask_scheduler, cfg.llm_concurrency, cfg.dask_timeout
        )
        progress = Progress(
            TextColumn("[bold]sweep"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("failed {task.fields[failed]}"),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("left"),
            TimeRemainingColumn(),
            console=console,
            disable=not cfg.progress or not jobs,
            transient=False,
        )
        with progress:
            task = progress.add_task("sweep", total=len(jobs), failed=0, rate="")
            for r in results:
                store.add(r, version)  # committed before anything else happens
                summary.done += 1
                summary.failed += _is_failed(r)
                el = time.perf_counter() - t0
                progress.update(
                    task,
                    advance=1,
                    failed=summary.failed,
                    rate=f"{summary.done / max(el, 1e-9):.1f} rep/s",
                )
        if cfg.attack_cells is not None:
            _attack_after(cfg, store, console)
    summary.wall = time.perf_counter() - t0
    return summary


def _attack_after(cfg: ExperimentConfig, store: ResultsStore, console: Console) -> None:
    """The worst-case attacks (``--attack``), stored once per (k, budget, seed, grid): a resumed
    sweep with the same settings does not search again."""
    from vah.experiments.attack import ATTACK_META, run_attacks

    assert cfg.attack_cells is not None
    want = {"cells": list(cfg.attack_cells), "budget": cfg.attack_budget, "seed": cfg.seed}
    have = store.meta_json(ATTACK_META)
    if have and not isinstance(have.get("cells"), list):  # stored before several k: one k
        have = {
            **have,
            "cells": [have.get("cells")],
            "rows": [{"cells": have.get("cells"), **r} for r in have.get("rows", [])],
        }
    grid = {
        (n, k, m)
        for n in (cfg.attack_robots or cfg.robots)
        for k in cfg.attack_cells
        for m in cfg.resolved_methods()
        if m not in ("nominal", "oracle")
    }
    if (
        have
        and {k: have.get(k) for k in want} == want
        and grid <= {(r["robots"], r["cells"], r["method"]) for r in have["rows"]}
    ):
        return
    store.set_meta(ATTACK_META, json.dumps(run_attacks(cfg, console), sort_keys=True))
