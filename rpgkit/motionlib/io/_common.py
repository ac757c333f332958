"""Helpers shared by the importers: array checks that name file and field, skill labels, variants."""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from rpgkit.atomic import write_atomic
from rpgkit.errors import MotionFormatError
from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.robot import g1


def field_array(data: dict, key: str, path: object, ndim: int | None = None,
                last: tuple[int, ...] | None = None, where: str = "") -> np.ndarray:
    """``data[key]`` as a float64 array; a clear error if it is missing or has the wrong shape."""
    name = f"{where}{key}"
    if key not in data or data[key] is None:
        raise MotionFormatError(path, name, f"required field missing (has {sorted(map(str, data))})")
    try:
        arr = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise MotionFormatError(path, name, f"expected a numeric array, got {type(data[key]).__name__}") from None
    if ndim is not None and arr.ndim != ndim:
        want = "(T, " + ", ".join(map(str, last or ())) + ")" if last else f"{ndim}-D"
        raise MotionFormatError(path, name, f"expected shape {want}, got {arr.shape}")
    if last is not None and tuple(arr.shape[1:]) != tuple(last):
        raise MotionFormatError(path, name, f"expected shape (T, {', '.join(map(str, last))}), got {arr.shape}")
    return arr


def variant_of_width(width: int, path: object, name: str) -> str:
    """The G1 variant whose joint count is ``width`` (23 or 29)."""
    for v in g1.VARIANTS:
        if len(g1.joint_names(v)) == width:
            return v
    raise MotionFormatError(path, name, f"expected 23 (g1_23dof) or 29 (g1_29dof) joint columns, got {width}")


_SKILL_PREFIXES = (r"^\d+-", r"^motions_", r"^raw_", r"^tairantestbed_", r"^smpl_", r"^video_")
_SKILL_SUFFIXES = (r"_filter_amass$", r"_amass$", r"_poses$", r"_stageii$")


def skill_from_name(name: str) -> str:
    """A short skill label from a clip key or file name.

    ``0-motions_raw_tairantestbed_smpl_video_kick_level1_filter_amass`` -> ``kick_level1``;
    ``Hooks_punch`` -> ``Hooks_punch``; a path-like PHC key keeps only its last component.
    """
    s = Path(str(name)).name
    s = re.sub(r"\.(pkl|npz|csv)$", "", s)
    changed = True
    while changed:
        before = s
        for pat in _SKILL_PREFIXES + _SKILL_SUFFIXES:
            s = re.sub(pat, "", s)
        changed = s != before
    return s or str(name)


def convert_variant(motion: RobotMotion, variant: str | None) -> RobotMotion:
    """The motion on another G1 variant: 29 -> 23 drops the wrists; 23 -> 29 holds them at 0 rad.

    Body poses are dropped when the joint set changes (they are recomputed by ``with_bodies``).
    """
    if variant is None or variant == motion.robot:
        return motion
    g1.check_variant(variant)
    target = g1.joint_names(variant)
    names = list(motion.joint_names)
    q = motion.joint_pos
    missing = [n for n in target if n not in names]
    if missing:  # only the (locked) wrists can be missing: hold them at zero
        if any(n not in g1.WRIST_JOINT_NAMES for n in missing):
            raise MotionFormatError(motion.source or "<motion>", "joint_names", f"missing joints {missing}")
        q = np.concatenate([q, np.zeros((q.shape[0], len(missing)))], axis=1)
        names += missing
    q = reorder_joints(q, names, target)
    return replace(motion, robot=variant, joint_names=target, joint_pos=q, body_names=(),
                   body_pos_w=None, body_quat_w=None)


def atomic_write(path: str | os.PathLike, write: Callable[[object], None], suffix: str) -> Path:
    """Call ``write(file)`` on a temp file next to ``path``, then rename it into place."""
    return write_atomic(path, write, suffix=suffix)
