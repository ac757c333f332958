"""Load torch checkpoints without running code from them.

``torch.load(weights_only=False)`` unpickles whatever a ``.pt`` file says, so a hostile checkpoint runs
its payload before rpgkit can look at it. Every rpgkit checkpoint (expert, gated bundle, runner state)
holds only tensors, numbers, strings, lists and dicts, which torch's ``weights_only`` unpickler reads.
The one extra allowed type is a plain numeric numpy array: gated bundles written before rpgkit stored
their reference clips as tensors hold numpy arrays (the committed ``runs/rpg_gate_stand`` among them).
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np
import torch

from rpgkit.errors import RpgkitError

# numpy arrays pickle as _reconstruct(ndarray, ...) + dtype + BUILD: no other callable is reachable.
_NUMPY_ARRAY_GLOBALS = [
    np._core.multiarray._reconstruct,
    (np._core.multiarray._reconstruct, "numpy.core.multiarray._reconstruct"),  # files written by numpy 1.x
    np.ndarray,
    np.dtype,
    *(getattr(np.dtypes, f"{k}DType") for k in ("Bool", "Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16",
                                               "UInt32", "UInt64", "Float16", "Float32", "Float64")),
]


class UnsafeCheckpointError(RpgkitError):
    """The checkpoint references a Python global that plain weights never need (it may be hostile)."""


def _refusal(path: Path, exc: Exception) -> RpgkitError:
    text = str(exc)
    m = re.search(r"GLOBAL ([\w.]+)|but got <class '([\w.]+)'>", text)
    if m:
        return UnsafeCheckpointError(
            f"{path}: refusing to load: the file references the Python object {m.group(1) or m.group(2)}; an rpgkit "
            "checkpoint holds only tensors, "
            "numbers, strings, lists and dicts (this file may run code when unpickled)"
        )
    return RpgkitError(f"{path}: not a readable torch checkpoint (expected a file written by torch.save; "
                       f"{exc.__class__.__name__} while reading it)")


def _check_plain_arrays(path: Path, obj: object, where: str = "") -> None:
    """Refuse numpy arrays of objects/strings: they are never weights (and only hide data)."""
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "biuf":
            raise RpgkitError(f"{path}: field {where or '<root>'!r}: array of dtype {obj.dtype} (expected numbers)")
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _check_plain_arrays(path, v, f"{where}.{k}" if where else str(k))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_plain_arrays(path, v, f"{where}[{i}]")


def load_checkpoint(path: str | os.PathLike, what: str = "checkpoint") -> dict:
    """The dict stored in the torch file ``path``, read with ``weights_only=True``, on the CPU.

    Raises :class:`RpgkitError` (one line naming the file) when the file is missing, is not a torch
    file, references any Python global beyond plain numpy arrays, or does not hold a dict.
    """
    path = Path(path)
    if not path.is_file():
        raise RpgkitError(f"{what} {path} not found" if not path.exists() else f"{path}: not a file (a {what})")
    try:
        with torch.serialization.safe_globals(_NUMPY_ARRAY_GLOBALS), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "pickle protocol 4 detected": the outcome is what counts
            obj = torch.load(path, map_location="cpu", weights_only=True)
    except OSError as exc:
        raise RpgkitError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    except Exception as exc:  # whatever a malformed or hostile file makes the unpickler raise
        raise _refusal(path, exc) from None
    if not isinstance(obj, dict):
        raise RpgkitError(f"{path}: not an rpgkit {what} (holds a {type(obj).__name__}, expected a dict)")
    _check_plain_arrays(path, obj)
    return obj
