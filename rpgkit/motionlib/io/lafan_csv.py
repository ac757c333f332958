"""Unitree LAFAN1-retargeting style ``.csv``: no header, one frame per row, 36 columns =
root position xyz [m], root quaternion **xyzw**, 29 G1 joint angles [rad] (URDF order), 30 Hz."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rpgkit.errors import MotionFormatError
from rpgkit.motionlib.io._common import atomic_write, convert_variant, skill_from_name
from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.robot import g1

LAFAN_FPS = 30.0
NUM_COLUMNS = 3 + 4 + len(g1.JOINT_NAMES_29)


def read_lafan_csv(path: str | os.PathLike, fps: float = LAFAN_FPS) -> RobotMotion:
    """A 29-DOF motion (convert with ``import_motion(..., robot="g1_23dof")`` to drop the wrists)."""
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    try:
        rows = np.loadtxt(path, delimiter=",", ndmin=2, dtype=np.float64)
    except ValueError as exc:
        raise MotionFormatError(path, None, f"expected {NUM_COLUMNS} comma-separated numbers per row, "
                                f"no header ({exc})") from None
    if rows.shape[1] != NUM_COLUMNS:
        raise MotionFormatError(path, "columns", f"expected {NUM_COLUMNS} columns (root xyz, quat xyzw, 29 joints), "
                                f"got {rows.shape[1]}")
    motion = RobotMotion(
        fps=fps, robot="g1_29dof", joint_names=g1.JOINT_NAMES_29, joint_pos=rows[:, 7:], root_pos=rows[:, :3],
        root_quat=rows[:, [6, 3, 4, 5]], skill=skill_from_name(path.stem), source=str(path), meta={"name": path.stem},
    )
    return motion.validate(path)


def write_lafan_csv(motion: RobotMotion, path: str | os.PathLike) -> Path:
    """Write 36-column rows (29-DOF; a 23-DOF motion gets its wrists at 0). The frame rate is not
    stored in the format: resample to 30 Hz first if the consumer assumes it."""
    m = convert_variant(motion.validate(), "g1_29dof")
    q = reorder_joints(m.joint_pos, m.joint_names, g1.JOINT_NAMES_29)
    rows = np.concatenate([m.root_pos, m.root_quat[:, [1, 2, 3, 0]], q], axis=1)
    return atomic_write(path, lambda f: np.savetxt(f, rows, delimiter=",", fmt="%.17g"), ".csv")
