"""Paths a run folder stores (its motions, its expert run) so they resolve from any working directory.

A relative path is stored relative to the run folder (committed runs work from any folder); an
absolute one stays absolute, with the ``RPGKIT_DATA`` prefix written as ``${RPGKIT_DATA}`` so the run
moves with the data. Runs written before this stored paths relative to the working directory, usually
the repository root: :func:`resolve_stored` also tries the run folder's parents.
"""

from __future__ import annotations

import os
from pathlib import Path

DATA_VAR = "RPGKIT_DATA"


def stored_path(path: str | os.PathLike, run_dir: str | os.PathLike) -> str:
    """How ``path`` (as the user gave it) is written into ``run_dir``'s config.yaml."""
    p = Path(path)
    if not p.is_absolute():
        return os.path.relpath(p.resolve(), Path(run_dir).resolve())
    data = os.environ.get(DATA_VAR)
    if data:
        try:
            return "${" + DATA_VAR + "}/" + str(p.resolve().relative_to(Path(data).resolve()))
        except ValueError:
            pass
    return str(p)


def resolve_stored(value: str, run_dir: str | os.PathLike) -> str:
    """The path a stored ``value`` names, for a run in ``run_dir`` (see the module docstring)."""
    text = os.path.expandvars(str(value))
    p = Path(text)
    if p.is_absolute():
        return text
    run_dir = Path(run_dir).resolve()
    for base in (run_dir, *run_dir.parents):
        candidate = Path(os.path.normpath(base / p))  # normpath: "../x" from a folder not made yet
        if candidate.exists():
            return str(candidate)
    return text


def restored_path(value: str, run_dir: str | os.PathLike, new_dir: str | os.PathLike) -> str:
    """A ``value`` that ``run_dir``'s config.yaml stores, as ``new_dir``'s config.yaml should store it:
    a relative path relative to ``new_dir`` now; an absolute one (or ``${RPGKIT_DATA}/...``) unchanged."""
    if str(value).startswith("${") or Path(os.path.expandvars(str(value))).is_absolute():
        return str(value)  # ${RPGKIT_DATA} may be unset here and still set where the run is used
    return os.path.relpath(Path(resolve_stored(value, run_dir)).resolve(), Path(new_dir).resolve())
