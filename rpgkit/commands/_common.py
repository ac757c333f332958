"""Shared CLI helpers: turn rpgkit errors into one clear line and a non-zero exit code."""

from __future__ import annotations

import contextlib
import errno
import sys

import typer
from rich.console import Console
from rich.text import Text

from rpgkit.errors import RpgkitError

# soft_wrap: an error stays one line however narrow the terminal (or a pipe's 80 columns) is
console = Console(stderr=True, soft_wrap=True)

# OS errors that are the user's situation (disk full, permissions, a path that is not what it should be)
_USER_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EROFS, errno.EISDIR, errno.ENOTDIR,
                errno.ENOENT, errno.EEXIST, errno.ENAMETOOLONG, errno.EFBIG}


def error_line(message: str) -> None:
    """Print ``error: message`` on stderr as one line; the message is plain text (no rich markup)."""
    console.print(Text.assemble(("error:", "bold red"), " ", message.replace("\n", " ")), highlight=False)
    sys.stderr.flush()


def os_error_message(exc: OSError) -> str:
    where = exc.filename if exc.filename is not None else "output"
    return f"{where}: {exc.strerror or exc}"


@contextlib.contextmanager
def user_errors():
    """Print an :class:`RpgkitError` (or a disk-full / permission error) as one line and exit with status 2."""
    try:
        yield
    except RpgkitError as exc:
        error_line(str(exc))
        raise typer.Exit(code=getattr(exc, "exit_code", 2)) from None
    except KeyboardInterrupt:
        error_line("interrupted (nothing half-written was kept)")
        raise typer.Exit(code=130) from None
    except OSError as exc:
        if exc.errno not in _USER_ERRNOS:
            raise
        error_line(os_error_message(exc))
        raise typer.Exit(code=2) from None


def skill_list(text: str | None) -> list[str] | None:
    """``--skills a,b`` as names (``None`` when the option is not given)."""
    return [s.strip() for s in text.split(",")] if text else None
