"""Package data: rpgkit's stand policy (``stand.pt``, an expert trained on ``stand.npz``, the G1 standing
still in the PBHC default pose for 10 s). Read through ``importlib.resources`` so it works from a wheel."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from importlib import resources
from pathlib import Path

STAND_POLICY = "stand.pt"
STAND_CLIP = "stand.npz"


@contextlib.contextmanager
def asset(name: str) -> Iterator[Path]:
    """A file path for the packaged asset ``name`` (a temporary copy when the package is zipped)."""
    with resources.as_file(resources.files(__name__) / name) as path:
        yield Path(path)
