"""Read ``.npz`` files field by field with errors that name the file and the field.

``np.load(allow_pickle=False)`` is safe but fails lazily, deep inside a reader, with numpy's words
("Object arrays cannot be loaded ...", "could not convert string to float"). :func:`read_npz` reads
every array up front and refuses object and complex arrays by name; :func:`number` and :func:`floats`
turn one field into a Python number / float64 array or say what was expected.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rpgkit.errors import MotionFormatError


class NpzFields(dict):
    """The arrays of an ``.npz`` by name; ``files`` and ``with`` work as for numpy's ``NpzFile``."""

    @property
    def files(self) -> list[str]:
        return list(self)

    def __enter__(self) -> NpzFields:
        return self

    def __exit__(self, *exc) -> None:
        return None


def read_npz(path: str | os.PathLike) -> NpzFields:
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    try:
        z = np.load(path, allow_pickle=False)
    except Exception as exc:  # zipfile/pickle errors are not helpful to a user
        raise MotionFormatError(path, None, f"not a readable .npz file ({exc.__class__.__name__})") from None
    out = NpzFields()
    with z:
        for key in z.files:
            try:
                arr = z[key]
            except ValueError:  # numpy refuses object arrays without allow_pickle
                raise MotionFormatError(path, key, "holds Python objects (an object array); expected numbers "
                                        "or text") from None
            except Exception as exc:
                raise MotionFormatError(path, key, f"cannot be read ({exc.__class__.__name__})") from None
            if arr.dtype.kind == "c":
                raise MotionFormatError(path, key, f"holds complex numbers ({arr.dtype}); expected real numbers")
            out[key] = arr
    return out


def number(path: str | os.PathLike, z: dict, key: str, kind: type = float) -> float | int:
    """Field ``key`` as one finite ``float``/``int`` (a scalar or a 1-element array)."""
    arr = np.asarray(z[key])
    if arr.size != 1 or arr.dtype.kind not in "iuf":
        raise MotionFormatError(path, key, f"expected one number, got {arr.dtype} array of shape {arr.shape}")
    v = arr.reshape(-1)[0].item()
    if not np.isfinite(v) or (kind is int and float(v) != int(v)):
        raise MotionFormatError(path, key, f"expected {'an integer' if kind is int else 'a finite number'}, got {v}")
    return kind(v)


def floats(path: str | os.PathLike, z: dict, key: str) -> np.ndarray | None:
    """Field ``key`` as a float64 array (``None`` when absent); text or booleans are refused."""
    if key not in z:
        return None
    arr = np.asarray(z[key])
    if arr.dtype.kind not in "iuf":
        raise MotionFormatError(path, key, f"expected numbers, got {arr.dtype} values")
    return arr.astype(np.float64)
