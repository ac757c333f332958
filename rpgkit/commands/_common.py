"""Shared CLI helpers: turn rpgkit errors into one clear line and a non-zero exit code."""

from __future__ import annotations

import contextlib
import sys

import typer
from rich.console import Console

from rpgkit.errors import RpgkitError

console = Console(stderr=True)


@contextlib.contextmanager
def user_errors():
    """Print an :class:`RpgkitError` as ``error: ...`` (no traceback) and exit with status 2."""
    try:
        yield
    except RpgkitError as exc:
        console.print(f"[bold red]error:[/] {exc}", highlight=False)
        sys.stderr.flush()
        raise typer.Exit(code=2) from None
