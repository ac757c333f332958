"""Robot-motion importers and exporters, one module per format, behind two functions.

``import_motion(path, fmt="auto", robot=None)`` reads one clip; ``import_motions(path)`` reads every
clip of a multi-clip file. ``export_motion(motion, path, fmt="auto")`` writes one. Formats:

=========  ===========================================================  ======  ======
name       what                                                         read    write
=========  ===========================================================  ======  ======
rpgkit     rpgkit ``.npz`` schema (:mod:`rpgkit.motionlib.schema`)      yes     yes
asap       ASAP/PBHC HumanoidVerse joblib ``.pkl`` (root_rot xyzw)      yes     yes
mjlab      mjlab/BeyondMimic/holosoma ``.npz`` (joint_pos, body_pos_w)  yes     yes
lafan_csv  Unitree LAFAN1-retargeting ``.csv`` (36 columns, 30 Hz)      yes     yes
gmr        GMR ``.pkl`` (fps, root_pos, root_rot xyzw, dof_pos)         yes     yes
=========  ===========================================================  ======  ======
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rpgkit.errors import MotionFormatError, UnknownNameError
from rpgkit.motionlib.io._common import convert_variant, skill_from_name
from rpgkit.motionlib.schema import RobotMotion, load_motion

FORMATS = ("rpgkit", "asap", "mjlab", "lafan_csv", "gmr")


def detect_format(path: str | os.PathLike) -> str:
    """The format of a motion file, from its extension and (for .npz/.pkl) its keys."""
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    ext = path.suffix.lower()
    if ext == ".csv":
        return "lafan_csv"
    if ext == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                keys = set(z.files)
        except Exception as exc:
            raise MotionFormatError(path, None, f"not a readable .npz file ({exc.__class__.__name__})") from None
        if "root_quat" in keys or "schema_version" in keys:
            return "rpgkit"
        if "body_pos_w" in keys or "joint_pos" in keys or "qpos" in keys:
            return "mjlab"
        raise MotionFormatError(path, None, f"unrecognised .npz motion (keys {sorted(keys)}); expected the rpgkit "
                                "schema (root_quat, joint_pos, ...) or mjlab (joint_pos, body_pos_w, ...)")
    if ext in (".pkl", ".pickle"):
        from rpgkit.motionlib.io.safe_pickle import safe_load_pickle

        data = safe_load_pickle(path)
        if isinstance(data, dict) and "dof_pos" in data and "root_pos" in data:
            return "gmr"
        return "asap"
    raise MotionFormatError(path, None, f"unknown motion file extension {ext!r}; valid: .npz, .pkl, .csv")


def _check_fmt(fmt: str) -> None:
    if fmt != "auto" and fmt not in FORMATS:
        raise UnknownNameError("motion format", fmt, ("auto", *FORMATS))


def import_motions(path: str | os.PathLike, fmt: str = "auto", robot: str | None = None) -> list[RobotMotion]:
    """Every clip in ``path`` (several only for multi-clip .pkl files), optionally on ``robot``."""
    _check_fmt(fmt)
    fmt = detect_format(path) if fmt == "auto" else fmt
    path = Path(path)
    if fmt == "rpgkit":
        m = load_motion(path)
        motions = [m if m.skill else _with_skill(m, skill_from_name(path.stem))]
    elif fmt == "asap":
        from rpgkit.motionlib.io.asap_pkl import read_asap_pkl

        motions = read_asap_pkl(path)
    elif fmt == "mjlab":
        from rpgkit.motionlib.io.mjlab_npz import read_mjlab_npz

        motions = [read_mjlab_npz(path)]
    elif fmt == "lafan_csv":
        from rpgkit.motionlib.io.lafan_csv import read_lafan_csv

        motions = [read_lafan_csv(path)]
    else:
        from rpgkit.motionlib.io.gmr_pkl import read_gmr_pkl

        motions = [read_gmr_pkl(path)]
    return [convert_variant(m, robot) for m in motions]


def import_motion(path: str | os.PathLike, fmt: str = "auto", robot: str | None = None) -> RobotMotion:
    """The single clip in ``path`` as a :class:`RobotMotion` (wxyz, radians, metres).

    Args:
        path: a motion file (.npz rpgkit or mjlab, .pkl ASAP/PBHC or GMR, .csv LAFAN-G1).
        fmt: one of :data:`FORMATS` or ``"auto"`` (extension + keys).
        robot: convert to this G1 variant (29 -> 23 drops the wrists); ``None`` keeps the file's.
    """
    motions = import_motions(path, fmt, robot)
    if len(motions) != 1:
        names = [m.meta.get("key", m.skill) for m in motions]
        raise MotionFormatError(path, None, f"file holds {len(motions)} clips {names}; use import_motions()")
    return motions[0]


def export_motion(motion: RobotMotion | list[RobotMotion], path: str | os.PathLike, fmt: str = "auto") -> Path:
    """Write ``motion`` to ``path`` atomically; ``fmt="auto"`` picks by extension (.npz rpgkit, .pkl asap,
    .csv lafan_csv). mjlab .npz and GMR .pkl need ``fmt`` given explicitly."""
    _check_fmt(fmt)
    path = Path(path)
    if fmt == "auto":
        by_ext = {".npz": "rpgkit", ".pkl": "asap", ".csv": "lafan_csv"}
        if path.suffix.lower() not in by_ext:
            raise MotionFormatError(path, None, f"cannot pick an exporter for {path.suffix!r}; valid: {list(by_ext)}")
        fmt = by_ext[path.suffix.lower()]
    motions = [motion] if isinstance(motion, RobotMotion) else list(motion)
    if fmt == "asap":
        from rpgkit.motionlib.io.asap_pkl import write_asap_pkl

        return write_asap_pkl(motions, path)
    if len(motions) != 1:
        raise MotionFormatError(path, None, f"format {fmt!r} holds one clip, got {len(motions)}")
    m = motions[0]
    if fmt == "rpgkit":
        return m.save(path)
    if fmt == "mjlab":
        from rpgkit.motionlib.io.mjlab_npz import write_mjlab_npz

        return write_mjlab_npz(m, path)
    if fmt == "lafan_csv":
        from rpgkit.motionlib.io.lafan_csv import write_lafan_csv

        return write_lafan_csv(m, path)
    from rpgkit.motionlib.io.gmr_pkl import write_gmr_pkl

    return write_gmr_pkl(m, path)


def _with_skill(m: RobotMotion, skill: str) -> RobotMotion:
    from dataclasses import replace

    return replace(m, skill=skill)


__all__ = ["FORMATS", "convert_variant", "detect_format", "export_motion", "import_motion", "import_motions",
           "skill_from_name"]
