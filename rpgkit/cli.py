"""The ``rpgkit`` command line: one thin sub-command per pipeline step (logic lives in the packages)."""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    name="rpgkit",
    help="Robust Policy Gating for multi-skill humanoid control on the Unitree G1.",
    no_args_is_help=True,
    pretty_exceptions_show_locals=False,
)

# Each module in rpgkit.commands defines `register(app)`; a module that fails to import (e.g. an
# optional dependency is missing) must not break the other commands, so its error is shown on use.
_COMMAND_MODULES = ("robot", "motion", "retarget", "video", "train", "eval", "deploy", "demo")


def _register_all() -> None:
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(f"rpgkit.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"rpgkit.commands.{name}":
                continue  # command not built yet
            raise
        module.register(app)


_register_all()


def main() -> None:  # pragma: no cover - console entry
    app()
