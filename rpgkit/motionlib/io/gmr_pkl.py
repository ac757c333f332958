"""GMR (General Motion Retargeting) robot-motion ``.pkl``: a plain pickle of a dict with ``fps``,
``root_pos (T,3)`` [m], ``root_rot (T,4)`` **xyzw**, ``dof_pos (T,J)`` [rad] in the robot's MuJoCo
joint order (29 for ``unitree_g1``), ``local_body_pos`` and ``link_body_list`` (often ``None``)."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np

from rpgkit.errors import MotionFormatError
from rpgkit.motionlib.io._common import atomic_write, field_array, skill_from_name, variant_of_width
from rpgkit.motionlib.io.safe_pickle import safe_load_pickle
from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.robot import g1


def read_gmr_pkl(path: str | os.PathLike) -> RobotMotion:
    path = Path(path)
    data = safe_load_pickle(path)
    if not isinstance(data, dict):
        raise MotionFormatError(path, None, "expected a dict with fps, root_pos, root_rot, dof_pos; "
                                f"got {type(data).__name__}")
    q = field_array(data, "dof_pos", path, ndim=2)
    variant = variant_of_width(q.shape[1], path, "dof_pos")
    root_pos = field_array(data, "root_pos", path, ndim=2, last=(3,))
    root_xyzw = field_array(data, "root_rot", path, ndim=2, last=(4,))
    if "fps" not in data:
        raise MotionFormatError(path, "fps", "required field missing")
    meta = {"name": path.stem}
    if data.get("local_body_pos") is not None:
        meta["local_body_pos"] = np.asarray(data["local_body_pos"], dtype=np.float64)
        meta["link_body_list"] = tuple(map(str, data.get("link_body_list") or ()))
    motion = RobotMotion(
        fps=float(np.asarray(data["fps"]).reshape(-1)[0]), robot=variant, joint_names=g1.joint_names(variant),
        joint_pos=q, root_pos=root_pos, root_quat=root_xyzw[:, [3, 0, 1, 2]], skill=skill_from_name(path.stem),
        source=str(path), meta=meta,
    )
    return motion.validate(path)


def write_gmr_pkl(motion: RobotMotion, path: str | os.PathLike) -> Path:
    motion.validate()
    q = reorder_joints(motion.joint_pos, motion.joint_names, g1.joint_names(motion.robot))
    fps = int(round(motion.fps)) if abs(motion.fps - round(motion.fps)) < 1e-9 else float(motion.fps)
    out = {"fps": fps, "root_pos": motion.root_pos.copy(), "root_rot": motion.root_quat[:, [1, 2, 3, 0]].copy(),
           "dof_pos": q.copy(), "local_body_pos": None, "link_body_list": None}
    return atomic_write(path, lambda f: pickle.dump(out, f, protocol=4), ".pkl")
