"""mjlab / BeyondMimic motion ``.npz`` (and holosoma-style variants that add name arrays).

Keys: ``fps`` (scalar or (1,)), ``joint_pos (T,J)`` [rad], ``joint_vel (T,J)``, ``body_pos_w (T,B,3)``,
``body_quat_w (T,B,4)`` **wxyz**, ``body_lin_vel_w``, ``body_ang_vel_w``; body 0 is the pelvis (the
root). mjlab writes MuJoCo order: the 29 joints of the G1 URDF and its 30 bodies (pelvis + the child
link of every joint). BeyondMimic (Isaac Lab) writes joints breadth-first (``joint_order="isaaclab"``).
Optional ``joint_names``/``body_names`` arrays, when present, take precedence over any order.
The holosoma retargeter's variant, ``qpos (T, 7+J)`` = MuJoCo free-joint qpos (xyz, quat **wxyz**)
followed by the joints, with ``fps``, is read too.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from rpgkit.errors import MotionFormatError, UnknownNameError
from rpgkit.motionlib.derive import angular_velocity, linear_velocity
from rpgkit.motionlib.io._common import (
    atomic_write,
    convert_variant,
    field_array,
    skill_from_name,
    variant_of_width,
)
from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.npz_fields import number, read_npz
from rpgkit.robot import g1

JOINT_ORDERS = ("mujoco", "isaaclab")
# mjlab's body order for the 29-DOF G1: pelvis, then the child link of each joint in URDF order
# (the waist pitch joint moves the torso).
def _child_link(joint: str) -> str:
    return "torso_link" if joint == "waist_pitch_joint" else joint.replace("_joint", "_link")


MJLAB_BODY_NAMES: tuple[str, ...] = ("pelvis", *map(_child_link, g1.JOINT_NAMES_29))


def isaaclab_joint_names(variant: str) -> tuple[str, ...]:
    """Joint order of Isaac Lab (BeyondMimic): breadth-first over the kinematic tree, i.e. the
    URDF (depth-first) order stably sorted by the depth of each joint's body."""
    from rpgkit.robot import load_robot

    m = load_robot(variant).mj_model
    names = g1.joint_names(variant)

    def depth(name: str) -> int:
        b, d = m.joint(name).bodyid[0], 0
        while b > 0:
            b, d = m.body_parentid[b], d + 1
        return d

    return tuple(sorted(names, key=depth))


def _names(z, key: str) -> tuple[str, ...] | None:
    return tuple(str(n) for n in z[key]) if key in z.files else None


def read_mjlab_npz(path: str | os.PathLike, joint_order: str = "mujoco") -> RobotMotion:
    """A mjlab/BeyondMimic npz as a :class:`RobotMotion`; the file's body poses are kept in ``meta``
    (``file_body_names``, ``file_body_pos_w``, ``file_body_quat_w``) for comparison with our FK."""
    path = Path(path)
    if joint_order not in JOINT_ORDERS:
        raise UnknownNameError("joint order", joint_order, JOINT_ORDERS)
    z = read_npz(path)  # object/complex arrays are refused here, by field
    with z:
        data = {k: z[k] for k in z.files}
        joint_names = _names(z, "joint_names")
        body_names = _names(z, "body_names")
    if "fps" not in data:
        raise MotionFormatError(path, "fps", f"required field missing (has {sorted(data)})")
    if "joint_pos" not in data and "qpos" in data:
        return _read_qpos(path, data, joint_names)
    q = field_array(data, "joint_pos", path, ndim=2)
    bpos = field_array(data, "body_pos_w", path, ndim=3, last=None)
    bquat = field_array(data, "body_quat_w", path, ndim=3)
    T, J = q.shape
    B = bpos.shape[1]
    if bpos.shape != (T, B, 3):
        raise MotionFormatError(path, "body_pos_w", f"expected shape ({T}, B, 3), got {bpos.shape}")
    if bquat.shape != (T, B, 4):
        raise MotionFormatError(path, "body_quat_w", f"expected shape ({T}, {B}, 4) wxyz, got {bquat.shape}")
    variant = variant_of_width(J, path, "joint_pos")
    if joint_names is None:
        joint_names = g1.joint_names(variant) if joint_order == "mujoco" else isaaclab_joint_names(variant)
    elif len(joint_names) != J:
        raise MotionFormatError(path, "joint_names", f"{len(joint_names)} names for {J} joint_pos columns")
    unknown = [n for n in joint_names if n not in g1.JOINT_NAMES_29]
    if unknown:
        raise MotionFormatError(path, "joint_names", f"unknown joints {unknown}; valid: {list(g1.JOINT_NAMES_29)}")
    if body_names is None:  # bodies follow the joints (pelvis, then each joint's child link)
        order = ("pelvis", *map(_child_link, joint_names))
        body_names = order if B == len(order) else tuple(f"body_{i}" for i in range(B))
    root = body_names.index("pelvis") if "pelvis" in body_names else 0
    fps = number(path, data, "fps")
    motion = RobotMotion(
        fps=fps, robot=variant, joint_names=g1.joint_names(variant),
        joint_pos=reorder_joints(q, joint_names, g1.joint_names(variant), path),
        root_pos=bpos[:, root], root_quat=bquat[:, root], skill=skill_from_name(path.stem), source=str(path),
        meta={"name": path.stem, "file_body_names": body_names, "file_body_pos_w": bpos, "file_body_quat_w": bquat},
    )
    return motion.validate(path)


def _read_qpos(path: Path, data: dict, joint_names: tuple[str, ...] | None) -> RobotMotion:
    qpos = field_array(data, "qpos", path, ndim=2)
    variant = variant_of_width(qpos.shape[1] - 7, path, "qpos")
    names = joint_names or g1.joint_names(variant)
    motion = RobotMotion(
        fps=number(path, data, "fps"), robot=variant, joint_names=g1.joint_names(variant),
        joint_pos=reorder_joints(qpos[:, 7:], names, g1.joint_names(variant), path), root_pos=qpos[:, :3],
        root_quat=qpos[:, 3:7], skill=skill_from_name(path.stem), source=str(path), meta={"name": path.stem},
    )
    return motion.validate(path)


def mjlab_arrays(motion: RobotMotion) -> dict[str, np.ndarray]:
    """The mjlab npz arrays of a motion: 29-DOF G1 in MuJoCo order (wrists at 0 if the motion has
    none), all 30 bodies by MuJoCo FK, velocities by finite differences."""
    from rpgkit.robot import load_robot

    m29 = convert_variant(motion.validate(), "g1_29dof")
    robot = load_robot("g1_29dof")
    model = robot.mj_model
    data = mujoco.MjData(model)
    idx = robot.mj_indices()
    body_ids = [model.body(n).id for n in MJLAB_BODY_NAMES]
    q = reorder_joints(m29.joint_pos, m29.joint_names, g1.JOINT_NAMES_29)
    T = q.shape[0]
    pos = np.empty((T, len(body_ids), 3))
    quat = np.empty((T, len(body_ids), 4))
    root_quat = m29.root_quat / np.linalg.norm(m29.root_quat, axis=1, keepdims=True)
    for t in range(T):
        data.qpos[:3] = m29.root_pos[t]
        data.qpos[3:7] = root_quat[t]
        data.qpos[idx.qpos] = q[t]
        mujoco.mj_kinematics(model, data)
        pos[t] = data.xpos[body_ids]
        quat[t] = data.xquat[body_ids]
    return {
        "fps": np.array([motion.fps]),
        "joint_pos": q,
        "joint_vel": linear_velocity(q, motion.fps),
        "body_pos_w": pos,
        "body_quat_w": quat,
        "body_lin_vel_w": linear_velocity(pos, motion.fps),
        "body_ang_vel_w": angular_velocity(quat, motion.fps),
        "joint_names": np.asarray(g1.JOINT_NAMES_29),
        "body_names": np.asarray(MJLAB_BODY_NAMES),
    }


def write_mjlab_npz(motion: RobotMotion, path: str | os.PathLike) -> Path:
    """Write a mjlab motion npz (atomic); float32 like mjlab's own converter."""
    arrays = {k: (v.astype(np.float32) if v.dtype.kind == "f" else v) for k, v in mjlab_arrays(motion).items()}
    return atomic_write(path, lambda f: np.savez(f, **arrays), ".npz")
