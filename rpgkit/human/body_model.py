"""User-supplied SMPL / SMPL-H / SMPL-X body models: exact rest joints from betas, numpy only.

The model files are licensed by the SMPL authors; rpgkit never ships or downloads them. A user passes
the ``.npz`` (or ``.pkl``) they obtained; we read ``v_template (V,3)``, ``shapedirs (V,3,B)`` and
``J_regressor (J,V)`` (dense or scipy-sparse) and compute
``J = J_regressor @ (v_template + shapedirs[..., :n] @ betas)``. Official ``.pkl`` files hold chumpy
arrays; they are read with a restricted unpickler that turns each chumpy object into its plain array,
so chumpy need not be installed and no arbitrary code runs.
"""

from __future__ import annotations

import io
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rpgkit.errors import MotionFormatError
from rpgkit.human import smpl

# SMPL-24 joint -> joint index in the model's own joint list (first 22 shared by all three models).
_HAND_INDEX = {24: (22, 23), 52: (25, 40), 55: (28, 43)}  # SMPL hands; SMPL-H/X middle-finger base
KINDS = {24: "smpl", 52: "smplh", 55: "smplx"}


@dataclass(frozen=True)
class BodyModel:
    """The shape part of an SMPL-family model.

    Attributes:
        kind: ``smpl``, ``smplh`` or ``smplx`` (from the number of joints of ``J_regressor``).
        v_template: (V, 3) mean-shape vertices [m], SMPL model frame (y-up).
        shapedirs: (V, 3, B) shape blend directions.
        j_regressor: (J, V) dense joint regressor.
        path: the file it came from.
    """

    kind: str
    v_template: np.ndarray
    shapedirs: np.ndarray
    j_regressor: np.ndarray
    path: str = ""

    @property
    def num_betas(self) -> int:
        return int(self.shapedirs.shape[2])

    def rest_joints_smpl_frame(self, betas: np.ndarray | None = None) -> np.ndarray:
        """All model joints (J, 3) in the rest pose for ``betas`` (extra betas ignored, missing ones 0)."""
        b = np.zeros(self.num_betas)
        if betas is not None:
            given = np.asarray(betas, dtype=np.float64).reshape(-1)[: self.num_betas]
            b[: given.size] = given
        verts = self.v_template + self.shapedirs @ b
        return self.j_regressor @ verts

    def offsets(self, betas: np.ndarray | None = None) -> np.ndarray:
        """SMPL-24 offsets (24, 3) in rpgkit's z-up convention (:mod:`rpgkit.human.smpl`)."""
        j = self.rest_joints_smpl_frame(betas)
        left, right = _HAND_INDEX[j.shape[0]]
        return smpl.offsets_from_rest_joints_smpl_frame(np.concatenate([j[:22], j[[left, right]]]))


class _ChumpyStub:
    """Stands in for ``chumpy.ch.Ch`` during unpickling; keeps the state so the array can be read."""

    def __init__(self, *args, **kwargs) -> None:
        self.state = None

    def __setstate__(self, state) -> None:
        self.state = state

    def array(self) -> np.ndarray:
        s = self.state
        if isinstance(s, dict):
            for key in ("x", "r", "_x"):
                if key in s:
                    return np.asarray(s[key])
            arrays = [v for v in s.values() if isinstance(v, np.ndarray)]
            if arrays:
                return max(arrays, key=lambda a: a.size)
        return np.asarray(s)


_ALLOWED = {
    ("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"), ("scipy.sparse.csc", "csc_matrix"),
    ("scipy.sparse._csc", "csc_matrix"), ("scipy.sparse.csr", "csr_matrix"),
    ("scipy.sparse._csr", "csr_matrix"), ("builtins", "object"), ("copy_reg", "_reconstructor"),
    ("copyreg", "_reconstructor"), ("__builtin__", "object"), ("_codecs", "encode"),
}


class _ModelUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        if module.startswith("chumpy"):
            return _ChumpyStub
        if (module, name) in _ALLOWED:
            import importlib

            return getattr(importlib.import_module(module.replace("copy_reg", "copyreg")
                                                   .replace("__builtin__", "builtins")), name)
        raise pickle.UnpicklingError(f"refusing to load {module}.{name} from a body-model file")


def _plain(x) -> np.ndarray:
    if isinstance(x, _ChumpyStub):
        return x.array()
    if hasattr(x, "toarray"):
        return x.toarray()
    return np.asarray(x)


def _read_fields(path: Path) -> dict:
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    if path.suffix == ".pkl":
        raw = path.read_bytes()
        return _ModelUnpickler(io.BytesIO(raw), encoding="latin1").load()
    raise MotionFormatError(path, None, "expected an SMPL-family model file (.npz or .pkl)")


def load_body_model(path: str | Path, gender: str = "neutral") -> BodyModel:
    """Read an SMPL / SMPL-H / SMPL-X model file, or pick ``SMPL*_<GENDER>.{npz,pkl}`` from a folder."""
    path = Path(path)
    if path.is_dir():
        found = sorted(p for p in path.rglob("*") if p.suffix in (".npz", ".pkl")
                       and gender.lower() in p.stem.lower())
        found = found or sorted(p for p in path.rglob("*") if p.suffix in (".npz", ".pkl"))
        if not found:
            raise MotionFormatError(path, None, "no SMPL/SMPL-H/SMPL-X model file (.npz/.pkl) in this folder")
        path = found[0]
    if not path.is_file():
        raise MotionFormatError(path, None, "body-model file not found")
    try:
        fields = _read_fields(path)
    except (pickle.UnpicklingError, ValueError, OSError, EOFError) as exc:
        raise MotionFormatError(path, None, f"not a readable body-model file ({exc})") from None
    missing = [k for k in ("v_template", "shapedirs", "J_regressor") if k not in fields]
    if missing:
        raise MotionFormatError(path, missing[0], f"required body-model field missing (has {sorted(fields)})")
    v = _plain(fields["v_template"]).astype(np.float64)
    sd = _plain(fields["shapedirs"]).astype(np.float64)
    jr = _plain(fields["J_regressor"]).astype(np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MotionFormatError(path, "v_template", f"expected (V, 3), got {v.shape}")
    if sd.ndim != 3 or sd.shape[:2] != v.shape:
        raise MotionFormatError(path, "shapedirs", f"expected ({v.shape[0]}, 3, B), got {sd.shape}")
    if jr.ndim != 2 or jr.shape[1] != v.shape[0] or jr.shape[0] not in KINDS:
        raise MotionFormatError(path, "J_regressor", f"expected (24|52|55, {v.shape[0]}), got {jr.shape}")
    # SMPL-X files append expression directions after the shape ones; keep at most 300 shape betas.
    return BodyModel(kind=KINDS[jr.shape[0]], v_template=v, shapedirs=sd[:, :, :300], j_regressor=jr,
                     path=str(path))
