"""Checks every command runs on its arguments before doing any work.

:func:`check_outputs` keeps a command from destroying what it reads: an output that is one of the
inputs, two outputs on one file, a file a run folder owns, a wrong extension for the output's format,
or a folder where a file is expected. :func:`positive` and friends give option values the same one-line
errors. Each command calls them with one line, so they carry across refactors of the commands.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from rpgkit.errors import RpgkitError

PathLike = str | os.PathLike

# What a run folder (`rpgkit train experts|gating --out`) owns: its checkpoints, logs and config.
RUN_OWNED_FOLDERS = ("experts", "gating", "tb")
RUN_OWNED_FILES = ("config.yaml", "metrics.csv", "runner_state.pt", "snapshot.json", "motions.yaml")


def _same(a: Path, b: Path) -> bool:
    if a.exists() and b.exists():
        try:
            return a.samefile(b)
        except OSError:
            return False
    return a.resolve() == b.resolve()


def run_folder_of(path: PathLike) -> Path | None:
    """The run folder that owns ``path`` (a checkpoint, log or config in it), or ``None``."""
    path = Path(path).resolve()
    for parent in path.parents:
        if (parent / "config.yaml").is_file() and any((parent / d).is_dir() for d in ("experts", "gating")):
            rel = path.relative_to(parent)
            if rel.parts[0] in RUN_OWNED_FOLDERS or str(rel) in RUN_OWNED_FILES:
                return parent
            return None
    return None


def check_outputs(
    inputs: Iterable[PathLike | None],
    outputs: Mapping[str, PathLike | None],
    suffixes: Mapping[str, tuple[str, ...]] | None = None,
    folders: Iterable[str] = (),
) -> None:
    """Refuse outputs that would overwrite an input, each other, or a run's files, or have the wrong type.

    Args:
        inputs: the files/folders the command reads (``None`` entries are skipped).
        outputs: ``{option name: path}`` of what it writes (``None``: not asked for).
        suffixes: ``{option name: allowed suffixes}`` (lower case, with the dot).
        folders: option names whose output is a folder (the others must not be existing folders).
    """
    ins = [Path(p) for p in inputs if p is not None]
    outs = {k: Path(v) for k, v in outputs.items() if v is not None}
    folders = set(folders)
    seen: dict[str, Path] = {}
    for name, out in outs.items():
        for src in ins:
            if _same(out, src):
                raise RpgkitError(f"{name} {out}: is the input {src}; writing it would destroy the input")
        for other, p in seen.items():
            if _same(out, p):
                raise RpgkitError(f"{name} {out}: is also {other}; each output needs its own file")
        seen[name] = out
        if name in folders:
            if out.exists() and not out.is_dir():
                raise RpgkitError(f"{name} {out}: is an existing file, expected a folder")
            continue
        if out.is_dir():
            raise RpgkitError(f"{name} {out}: is a folder, expected a file name")
        allowed = (suffixes or {}).get(name)
        if allowed and out.suffix.lower() not in allowed:
            got = out.suffix or 'no suffix'
            raise RpgkitError(f"{name} {out}: wrong file type {got!r} for this output; valid: {list(allowed)}")
        if (run := run_folder_of(out)) is not None:
            raise RpgkitError(f"{name} {out}: is a file of the run folder {run} (checkpoints, logs, config); "
                              "write it outside the run's files")
        _check_writable(name, out)


def _check_writable(name: str, out: Path) -> None:
    """Refuse an output whose folder exists but cannot be written (before hours of work are spent)."""
    folder = out.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if folder.is_dir() and not os.access(folder, os.W_OK | os.X_OK):
        raise RpgkitError(f"{name} {out}: the folder {folder} is not writable")
    if folder.exists() and not folder.is_dir():
        raise RpgkitError(f"{name} {out}: {folder} is a file, not a folder")


def positive(name: str, value: float | None, allow_zero: bool = False) -> None:
    """Refuse a non-finite, negative (or zero) option value with one line naming the option."""
    if value is None:
        return
    if isinstance(value, float) and not math.isfinite(value):
        raise RpgkitError(f"{name}: {value} is not a finite number")
    if value < 0 or (value == 0 and not allow_zero):
        raise RpgkitError(f"{name}: {value} must be {'>= 0' if allow_zero else '> 0'}")


def check_device(name: str, device: str | None) -> None:
    """Refuse a torch device string that is malformed or names hardware this machine lacks."""
    if device is None:
        return
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError, ValueError):
        raise RpgkitError(f"{name}: {device!r} is not a device (expected cpu, cuda or cuda:N)") from None
    if dev.type == "cpu":
        return
    if dev.type != "cuda":
        raise RpgkitError(f"{name}: {device!r} is not supported (expected cpu, cuda or cuda:N)")
    if not torch.cuda.is_available():
        raise RpgkitError(f"{name}: {device!r} asked for, but this machine has no CUDA device (use cpu)")
    if dev.index is not None and dev.index >= torch.cuda.device_count():
        raise RpgkitError(f"{name}: {device!r}: only {torch.cuda.device_count()} CUDA device(s) here")
