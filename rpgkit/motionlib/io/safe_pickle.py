"""Load joblib/pickle motion files without running code from them.

ASAP, PBHC and GMR ship motions as pickles; ``pickle.load`` on such a file runs whatever its
``__reduce__`` says. :class:`RestrictedUnpickler` only resolves the few globals that plain numeric
data needs (numpy arrays, dtypes, scalars, joblib's array wrapper) and refuses everything else, so a
hostile file fails with :class:`UnsafePickleError` before any of its code can run.
"""

from __future__ import annotations

import io
import os
import pickle
from pathlib import Path

import numpy as np
from joblib import numpy_pickle
from joblib.numpy_pickle import NumpyArrayWrapper, NumpyUnpickler

from rpgkit.errors import MotionFormatError

# (module, name) pairs a motion pickle may reference. numpy moved ``core`` to ``_core`` in 2.0,
# files written by either version name one of them.
ALLOWED_GLOBALS: frozenset[tuple[str, str]] = frozenset(
    {
        ("joblib.numpy_pickle", "NumpyArrayWrapper"),
        ("numpy", "ndarray"),
        ("numpy", "dtype"),
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy._core.multiarray", "scalar"),
        ("numpy.core.numeric", "_frombuffer"),
        ("numpy._core.numeric", "_frombuffer"),
        ("collections", "OrderedDict"),
        ("builtins", "slice"),
        # pickle protocols 0-2 write an array's bytes as _codecs.encode(latin-1 str): a pure function
        ("_codecs", "encode"),
    }
)
# numpy scalar types (np.float32 etc.) are referenced via ``numpy.dtypes`` in numpy >= 1.25.
_ALLOWED_DTYPE_CLASSES = {t.__name__ for t in np.dtypes.__dict__.values() if isinstance(t, type)}


class UnsafePickleError(MotionFormatError):
    """The pickle references a global that plain motion data never needs (it may be hostile)."""


class RestrictedUnpickler(NumpyUnpickler):
    """joblib's numpy unpickler with a ``find_class`` whitelist and no object arrays."""

    dispatch = NumpyUnpickler.dispatch.copy()

    def __init__(self, path: object, file_handle) -> None:
        super().__init__(str(path), file_handle, ensure_native_byte_order=True)
        self._path = path

    def find_class(self, module: str, name: str):
        allowed = (module, name) in ALLOWED_GLOBALS or (module == "numpy.dtypes" and name in _ALLOWED_DTYPE_CLASSES)
        if not allowed:
            raise UnsafePickleError(
                self._path, None, f"refusing to load global {module}.{name}: motion pickles may only contain "
                "numpy arrays, numbers, strings, lists and dicts (the file may be hostile)"
            )
        return super().find_class(module, name)

    def load_build(self) -> None:
        # joblib's own ``load_build`` swaps its array wrapper for the array it reads; we check the
        # wrapper first, because object arrays carry a nested pickle that motion data never needs.
        numpy_pickle.Unpickler.load_build(self)
        top = self.stack[-1]
        if isinstance(top, NumpyArrayWrapper):
            if top.dtype.hasobject:
                raise UnsafePickleError(self._path, None, "refusing to load an object array (dtype=object)")
            self.stack[-1] = top.read(self, self.ensure_native_byte_order)

    dispatch[pickle.BUILD[0]] = load_build


def safe_load_pickle(path: str | os.PathLike) -> object:
    """Unpickle a (joblib or plain, optionally compressed) pickle file through the whitelist."""
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    with open(path, "rb") as raw:
        try:
            with numpy_pickle._validate_fileobject_and_memmap(raw, str(path)) as (fobj, _):
                if isinstance(fobj, str):
                    raise MotionFormatError(path, None, "joblib < 0.10 pickles are not supported")
                return RestrictedUnpickler(path, fobj).load()
        except MotionFormatError:
            raise
        except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, IndexError,
                KeyError, io.UnsupportedOperation) as exc:
            raise MotionFormatError(path, None, f"not a readable pickle ({exc.__class__.__name__}: {exc})") from None
