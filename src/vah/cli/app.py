"""The typer application every command module registers on, and the option vocabulary
every command shares (one spelling, one help text, one default style: ``[default: X]``)."""

from __future__ import annotations

from pathlib import Path

import typer
import typer.core

import vah
from vah.registry import load_plugins


def _plain_usage_names() -> None:
    """Help as users read it: ``TRACE...`` not ``{traces}...``, and no ``<bool>`` beside a flag.

    Typer >= 0.16 draws both; we keep its layout and only drop these two decorations.
    """
    arg, opt = getattr(typer.core, "TyperArgument", None), getattr(typer.core, "TyperOption", None)
    if arg is not None and hasattr(arg, "_usage_display_name"):

        def usage_name(self) -> str:
            name = (self.metavar or self.name or "").upper()
            name = name if self.required else f"[{name}]"
            return name + ("..." if self.nargs != 1 else "")

        arg._usage_display_name = usage_name
    if opt is not None and hasattr(opt, "display_type_rich"):
        base = opt.display_type_rich

        def display_type(self, ctx):
            return None if (self.is_flag or self.count) else base(self, ctx)

        opt.display_type_rich = display_type


_plain_usage_names()

app = typer.Typer(
    no_args_is_help=True,
    add_completion=False,
    help="vah: Verify-Adapt-Hold for manipulated claims in LLM-powered robot fleets.",
    pretty_exceptions_enable=False,
)
layout_app = typer.Typer(no_args_is_help=True, help="Inspect layouts.")
app.add_typer(layout_app, name="layout")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"vah {vah.__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print `vah <version>` and exit."
    ),
) -> None:
    """vah: Verify-Adapt-Hold for manipulated claims in LLM-powered robot fleets."""
    load_plugins()  # installed plug-ins (entry-point group vah.plugins) before any command


# ------------------------------------------------------------------ shared options
PLUGIN_HELP = (
    "A plug-in to load first: a .py file or an importable module that registers methods or "
    "verifiers (repeatable; installed `vah.plugins` entry points load on their own)."
)
CATEGORY_CHOICES = ("none", "low", "high", "mixed", "kill")


def plugin_option() -> list[str]:
    return typer.Option([], "--plugin", help=PLUGIN_HELP, metavar="MODULE_OR_FILE.py")


def use_plugins(plugins: list[str] | None) -> list[str]:
    """Load the command's ``--plugin`` values (after the installed ones); their keys."""
    return load_plugins(plugins or [], installed=False)


def method_names() -> str:
    from vah.methods import METHODS

    return ", ".join(METHODS.names())


def verifier_names() -> str:
    from vah.verification import VERIFIERS

    return ", ".join(VERIFIERS.names())


def out_option(default: Path | None, what: str):
    return typer.Option(default, "--out", "-o", help=what, metavar="PATH")


__all__ = [
    "CATEGORY_CHOICES",
    "app",
    "layout_app",
    "method_names",
    "out_option",
    "plugin_option",
    "use_plugins",
    "verifier_names",
]
