"""ASAP / PBHC (HumanoidVerse, PHC) joblib ``.pkl`` motions.

A file holds ``{clip_name: clip}`` with, per clip: ``root_trans_offset (T,3)`` pelvis position [m],
``root_rot (T,4)`` **xyzw**, ``dof (T,23|29)`` [rad] in ASAP order, ``pose_aa (T,1+J+3,3)`` (root
rotation vector, ``dof * joint axis``, zeros for the three extended bodies), ``fps``, optionally
``smpl_joints (T,K,3)`` and ``contact_mask (T,2)`` (PBHC).
"""

from __future__ import annotations

import os
from pathlib import Path

import joblib
import numpy as np

from rpgkit.errors import MotionFormatError
from rpgkit.motionlib.io._common import atomic_write, field_array, skill_from_name, variant_of_width
from rpgkit.motionlib.io.safe_pickle import safe_load_pickle
from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.robot import g1

_CLIP_KEYS = ("root_trans_offset", "root_rot", "dof")


def _is_clip(obj: object) -> bool:
    return isinstance(obj, dict) and all(k in obj for k in _CLIP_KEYS)


def read_asap_pkl(path: str | os.PathLike) -> list[RobotMotion]:
    """Every clip of an ASAP/PBHC pkl (through the restricted unpickler), root quaternion -> wxyz."""
    path = Path(path)
    data = safe_load_pickle(path)
    if _is_clip(data):  # a bare clip without the name level
        data = {path.stem: data}
    if not isinstance(data, dict) or not data:
        raise MotionFormatError(path, None, f"expected a dict {{clip_name: clip}}, got {type(data).__name__}")
    motions = []
    for key, clip in data.items():
        where = f"[{key!r}]." if len(data) > 1 else ""
        if not isinstance(clip, dict):
            raise MotionFormatError(path, str(key), f"expected a clip dict, got {type(clip).__name__}")
        dof = field_array(clip, "dof", path, ndim=2, where=where)
        variant = variant_of_width(dof.shape[1], path, f"{where}dof")
        T = dof.shape[0]
        root_pos = field_array(clip, "root_trans_offset", path, ndim=2, last=(3,), where=where)
        root_xyzw = field_array(clip, "root_rot", path, ndim=2, last=(4,), where=where)
        contact = None
        if "contact_mask" in clip:
            contact = field_array(clip, "contact_mask", path, ndim=2, last=(2,), where=where)
        if "fps" not in clip:
            raise MotionFormatError(path, f"{where}fps", "required field missing")
        meta = {"key": str(key)}
        if "smpl_joints" in clip:
            meta["smpl_joints"] = field_array(clip, "smpl_joints", path, ndim=3, where=where)
        for name, arr in (("root_trans_offset", root_pos), ("root_rot", root_xyzw), ("contact_mask", contact)):
            if arr is not None and arr.shape[0] != T:
                raise MotionFormatError(path, f"{where}{name}", f"expected {T} frames like 'dof', got {arr.shape[0]}")
        single = len(data) == 1
        name = path.stem if single else Path(str(key)).name
        motion = RobotMotion(
            fps=float(np.asarray(clip["fps"]).reshape(-1)[0]),
            robot=variant,
            joint_names=g1.joint_names(variant),
            joint_pos=dof,
            root_pos=root_pos,
            root_quat=root_xyzw[:, [3, 0, 1, 2]],
            contact=contact,
            skill=skill_from_name(name),
            source=f"{path}" if single else f"{path}:{key}",
            meta={"name": name, **meta},
        )
        motions.append(motion.validate(f"{path}" if single else f"{path}[{key!r}]"))
    return motions


def joint_axes(variant: str) -> np.ndarray:
    """(J, 3) rotation axis of each joint (in its parent body frame) from the robot model, ASAP order."""
    from rpgkit.robot import load_robot

    m = load_robot(variant).mj_model
    return np.stack([m.joint(n).axis.copy() for n in g1.joint_names(variant)])


def pose_aa(motion: RobotMotion) -> np.ndarray:
    """(T, 1+J+3, 3) PHC ``pose_aa``: root rotation vector, ``dof * axis`` per joint, 3 extended zeros."""
    from scipy.spatial.transform import Rotation

    q = reorder_joints(motion.joint_pos, motion.joint_names, g1.joint_names(motion.robot))
    root = Rotation.from_quat(motion.root_quat[:, [1, 2, 3, 0]]).as_rotvec()
    joints = q[:, :, None] * joint_axes(motion.robot)[None]
    ext = np.zeros((q.shape[0], len(g1.EXTENDED_BODIES), 3))
    return np.concatenate([root[:, None], joints, ext], axis=1)


def clip_dict(motion: RobotMotion) -> dict:
    """One HumanoidVerse clip (float32 arrays, root_rot xyzw, integer fps when it is one)."""
    motion.validate()
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    dof = reorder_joints(motion.joint_pos, motion.joint_names, g1.joint_names(motion.robot))
    fps = int(round(motion.fps)) if abs(motion.fps - round(motion.fps)) < 1e-9 else float(motion.fps)
    clip = {
        "root_trans_offset": f32(motion.root_pos),
        "pose_aa": f32(pose_aa(motion)),
        "dof": f32(dof),
        "root_rot": f32(motion.root_quat[:, [1, 2, 3, 0]]),
    }
    if "smpl_joints" in motion.meta:
        clip["smpl_joints"] = f32(motion.meta["smpl_joints"])
    clip["fps"] = fps
    if motion.contact is not None:
        clip["contact_mask"] = np.asarray(motion.contact, dtype=np.float64)
    return clip


def write_asap_pkl(motions: RobotMotion | list[RobotMotion], path: str | os.PathLike) -> Path:
    """Write clips as a HumanoidVerse motion pkl (atomic). Keys are the clips' ``meta['key']`` or names."""
    motions = [motions] if isinstance(motions, RobotMotion) else list(motions)
    out: dict[str, dict] = {}
    for i, m in enumerate(motions):
        key = m.meta.get("key") or m.meta.get("name") or m.skill or f"motion_{i}"
        if key in out:
            key = f"{key}_{i}"
        out[key] = clip_dict(m)
    return atomic_write(path, lambda f: joblib.dump(out, f), ".pkl")
