"""Hostile and broken input files, made at test time (no binaries in the repository)."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import torch


class Payload:
    """Unpickling this runs ``touch MARKER`` (what a hostile checkpoint would do, harmlessly)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch '{self.marker}'",))


def hostile_checkpoint(path: Path, marker: Path, fields: dict | None = None) -> Path:
    """A torch file shaped like an rpgkit checkpoint whose pickle calls ``os.system``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({**(fields or {}), "kind": "rpgkit_gated_policy", "payload": Payload(marker)}, path)
    return path


def hostile_pickle(path: Path, marker: Path, protocol: int = pickle.HIGHEST_PROTOCOL) -> Path:
    """A plain pickle (no torch container) with the same payload."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps({"fps": 30.0, "payload": Payload(marker)}, protocol=protocol))
    return path
