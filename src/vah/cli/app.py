"""The typer application every command module registers on."""

from __future__ import annotations

import typer

app = typer.Typer(
    no_args_is_help=True,
    add_completion=False,
    help="vah: Verify-Adapt-Hold for manipulated claims in LLM-powered robot fleets.",
    pretty_exceptions_enable=False,
)
layout_app = typer.Typer(no_args_is_help=True, help="Inspect layouts.")
app.add_typer(layout_app, name="layout")
