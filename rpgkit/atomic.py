"""Atomic file writes: write next to the target, then rename, so no half-written file is ever left."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import BinaryIO


class PendingFile:
    """A temporary path ``tmp`` beside ``path`` that becomes ``path`` on :meth:`commit`, for a writer that
    stays open across a loop (a video); :meth:`discard` removes it.

    The temp name keeps the target's suffix (writers such as imageio pick the format from it). The
    file ends up readable by others (0644), not 0600 as ``mkstemp`` creates it.
    """

    def __init__(self, path: str | os.PathLike, suffix: str | None = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        suffix = self.path.suffix if suffix is None else suffix
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.stem}.", suffix=suffix)
        os.close(fd)
        self.tmp = Path(tmp)

    def commit(self) -> Path:
        os.chmod(self.tmp, 0o644)
        os.replace(self.tmp, self.path)
        return self.path

    def discard(self) -> None:
        self.tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``, on error removed."""
    pending = PendingFile(path, suffix)
    try:
        yield pending.tmp
        pending.commit()
    finally:
        pending.discard()


def write_atomic(path: str | os.PathLike, write: Callable[[BinaryIO], None], suffix: str | None = None) -> Path:
    """Call ``write(file)`` on a binary temp file beside ``path``, then rename it into place."""
    with atomic_path(path, suffix) as tmp, open(tmp, "wb") as f:
        write(f)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)
