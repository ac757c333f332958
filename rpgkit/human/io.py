"""One entry point for human motion files: ``read_human_motion(path, fmt="auto")``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rpgkit.errors import MotionFormatError, UnknownNameError
from rpgkit.human.clip import HumanClip

FORMATS = ("auto", "amass", "bvh", "gvhmr", "clip")
SUFFIXES = (".npz", ".bvh", ".pt")


def detect_format(path: Path) -> str:
    """``bvh`` for .bvh, ``gvhmr`` for .pt, ``clip`` for an rpgkit clip npz, ``amass`` for other npz."""
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        return "bvh"
    if suffix == ".pt":
        return "gvhmr"
    if suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                return "clip" if "joints" in z.files and "joint_names" in z.files else "amass"
        except Exception as exc:
            raise MotionFormatError(path, None, f"not a readable .npz file ({exc.__class__.__name__})") from None
    raise MotionFormatError(path, None, f"cannot tell the format from suffix {suffix!r}; pass fmt "
                            f"(valid: {list(FORMATS)}); known suffixes: {list(SUFFIXES)}")


def read_human_motion(path: str | Path, fmt: str = "auto", *, height: float | None = None,
                      body_model=None, bvh_preset: str = "auto", bvh_map: dict[str, str] | None = None,
                      fps: float | None = None) -> HumanClip:
    """Read any supported human motion into a z-up, metre :class:`HumanClip`.

    Args:
        fmt: ``auto``, ``amass`` (AMASS / ASAP SMPL npz), ``bvh``, ``gvhmr`` (hmr4d_results.pt), ``clip``.
        height: subject stature [m] for the built-in SMPL skeleton (SMPL inputs only).
        body_model: SMPL/SMPL-H/SMPL-X model file or folder: exact joints from betas (SMPL inputs).
        bvh_preset / bvh_map: BVH joint naming (see :mod:`rpgkit.human.bvh`).
        fps: frame rate for GVHMR results (which do not store one; default 30).
    """
    from rpgkit.human import amass, bvh
    from rpgkit.human.clip import load_human_clip

    path = Path(path)
    if fmt not in FORMATS:
        raise UnknownNameError("format", fmt, FORMATS)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    kind = detect_format(path) if fmt == "auto" else fmt
    if kind == "bvh":
        return bvh.read_bvh(path, preset=bvh_preset, mapping=bvh_map)
    if kind == "gvhmr":
        return amass.read_gvhmr(path, fps=fps or 30.0, height=height, body_model=body_model)
    if kind == "amass":
        return amass.read_amass(path, height=height, body_model=body_model)
    return load_human_clip(path, height=height)
