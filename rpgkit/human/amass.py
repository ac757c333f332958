"""AMASS-style SMPL npz files (AMASS, the ASAP SMPL clips) and GVHMR ``hmr4d_results.pt``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from rpgkit.errors import MotionFormatError
from rpgkit.human import smpl
from rpgkit.human.clip import HumanClip
from rpgkit.npz_fields import floats, number, read_npz


def choose_offsets(betas: np.ndarray | None, height: float | None, body_model=None,
                   gender: str = "neutral") -> np.ndarray:
    """SMPL-24 offsets: exact from a body model (path or :class:`BodyModel`) when given, else built-in."""
    if body_model is not None:
        from rpgkit.human.body_model import BodyModel, load_body_model

        bm = body_model if isinstance(body_model, BodyModel) else load_body_model(body_model, gender)
        off = bm.offsets(betas)
        if height is not None:  # an explicit stature still wins: scale the exact shape to it
            off = off * (height / smpl.stature(off))
        return off
    return smpl.builtin_offsets(height=height, betas=betas)


def up_axis(joints: np.ndarray) -> np.ndarray:
    """The signed world axis (3,) the body stands along (pelvis -> head, median over frames), e.g. +y."""
    up = np.median(joints[:, 15] - joints[:, 0], axis=0)
    axis = np.zeros(3)
    k = int(np.argmax(np.abs(up)))
    axis[k] = np.sign(up[k]) or 1.0
    return axis


def turn_to_z_up(axis: np.ndarray) -> np.ndarray:
    """Rotation matrix taking the signed world axis ``axis`` to +z (+y -> +z is +90 deg about x)."""
    if axis[2] > 0:
        return np.eye(3)
    if axis[2] < 0:
        return np.diag([1.0, -1.0, -1.0])
    return Rotation.align_vectors([[0.0, 0.0, 1.0]], [axis])[0].as_matrix()


def to_z_up(poses24: np.ndarray, trans: np.ndarray, offsets: np.ndarray, axis: np.ndarray):
    """Turn an SMPL sequence whose body stands along ``axis`` so it stands along +z. Returns (poses, trans)."""
    turn = turn_to_z_up(axis)
    if np.allclose(turn, np.eye(3)):
        return poses24, trans
    root = Rotation.from_matrix(turn) * Rotation.from_rotvec(poses24[:, 0])
    out = poses24.copy()
    out[:, 0] = root.as_rotvec()
    # pelvis = trans + offsets[0] (unrotated) must turn with the world: solve for the new trans.
    new_trans = (trans + offsets[0]) @ turn.T - offsets[0]
    return out, new_trans


def _pose_to_storage(poses24: np.ndarray, original: np.ndarray) -> np.ndarray:
    """Write the (possibly re-rooted) 24-joint pose back in the file's own layout (72/156/165)."""
    out = np.array(original, dtype=np.float64, copy=True)
    if out.shape[1] == 72:
        return poses24.reshape(-1, 72)
    out[:, :66] = poses24[:, :22].reshape(-1, 66)
    return out


def _check_frames(path: object, T: int, arrays: dict[str, np.ndarray]) -> None:
    """At least two frames and finite values before any forward kinematics or SVD sees them."""
    if T < 2:
        raise MotionFormatError(path, "poses", f"expected at least 2 frames, got {T}")
    for name, arr in arrays.items():
        if not np.all(np.isfinite(arr)):
            bad = tuple(np.argwhere(~np.isfinite(arr))[0].tolist())
            raise MotionFormatError(path, name, f"contains NaN/inf (first at index {bad})")


def clip_from_smpl(poses: np.ndarray, trans: np.ndarray, fps: float, betas=None, gender="neutral",
                   source="", offsets=None, height=None, body_model=None, up: str = "auto",
                   path: object = "<smpl>") -> HumanClip:
    """A z-up :class:`HumanClip` from SMPL parameters (any up axis; ``up`` = auto, x, y, z, -x, -y, -z)."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim == 3:
        poses = poses.reshape(poses.shape[0], -1)
    p24 = smpl.as_pose_array(poses, path)
    T = p24.shape[0]
    trans = np.asarray(trans, dtype=np.float64)
    if trans.shape != (T, 3):
        raise MotionFormatError(path, "trans", f"expected ({T}, 3), got {trans.shape}")
    _check_frames(path, T, {"poses": p24, "trans": trans})
    betas = np.zeros(0) if betas is None else np.asarray(betas, dtype=np.float64).reshape(-1)
    off = offsets if offsets is not None else choose_offsets(betas, height, body_model, gender)
    if up == "auto":
        axis = up_axis(smpl.smpl_fk(p24, trans, off))
    elif up in ("x", "y", "z", "-x", "-y", "-z"):
        axis = np.zeros(3)
        axis["xyz".index(up[-1])] = -1.0 if up.startswith("-") else 1.0
    else:
        raise MotionFormatError(path, "up", f"unknown up axis {up!r}; valid: ['auto', 'x', 'y', 'z', '-x', '-y', '-z']")
    p24, trans = to_z_up(p24, trans, off, axis)
    joints = smpl.smpl_fk(p24, trans, off)
    if np.median(joints[:, 15, 2] - joints[:, 0, 2]) < 0:
        raise MotionFormatError(path, "poses", "the body stands upside down (head below pelvis); "
                                "pass up='z' or check the root orientation")
    clip = HumanClip(fps=float(fps), joint_names=smpl.JOINT_NAMES, joints=joints,
                     poses=_pose_to_storage(p24, poses), trans=trans, betas=betas, gender=str(gender),
                     source=source)
    return clip.validate(path)


def read_amass(path: str | Path, offsets=None, height=None, body_model=None, up: str = "auto") -> HumanClip:
    """Read an AMASS npz (``poses``, ``trans``, ``betas``, ``gender``, ``mocap_framerate`` or ``fps``)."""
    path = Path(path)
    z = read_npz(path)  # object/complex arrays are refused here, by field
    with z:
        files = set(z.files)
        for key in ("poses", "trans"):
            if key not in files:
                raise MotionFormatError(path, key, f"required AMASS field missing (file has {sorted(files)})")
        fps_key = next((k for k in ("mocap_framerate", "mocap_frame_rate", "fps") if k in files), None)
        if fps_key is None:
            raise MotionFormatError(path, "mocap_framerate", f"frame rate missing: expected 'mocap_framerate' "
                                    f"or 'fps' (file has {sorted(files)})")
        gender = z["gender"] if "gender" in files else np.asarray("neutral")
        gender = gender.tobytes().decode().strip("\x00") if gender.dtype.kind == "S" else str(gender)
        return clip_from_smpl(floats(path, z, "poses"), floats(path, z, "trans"), number(path, z, fps_key),
                              betas=floats(path, z, "betas"), gender=gender,
                              source=f"amass:{path.name}", offsets=offsets, height=height,
                              body_model=body_model, up=up, path=path)


def read_gvhmr(path: str | Path, fps: float = 30.0, offsets=None, height=None, body_model=None,
               up: str = "auto") -> HumanClip:
    """Read GVHMR's ``hmr4d_results.pt`` (``smpl_params_global``: global_orient, body_pose, betas, transl).

    GVHMR writes a gravity-aligned y-up world; the up axis is detected and turned to z-up.
    """
    import torch

    path = Path(path)
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise MotionFormatError(path, None, f"not a readable torch file ({exc.__class__.__name__})") from None
    if not isinstance(data, dict) or "smpl_params_global" not in data:
        keys = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise MotionFormatError(path, "smpl_params_global", f"expected GVHMR results (has {keys})")
    g = data["smpl_params_global"]
    for key in ("global_orient", "body_pose", "transl"):
        if key not in g:
            raise MotionFormatError(path, f"smpl_params_global.{key}", f"missing (has {sorted(g)})")
    arr = lambda k: np.asarray(g[k].detach().cpu().numpy(), dtype=np.float64)  # noqa: E731
    orient, body, transl = arr("global_orient"), arr("body_pose"), arr("transl")
    T = orient.shape[0]
    body = body.reshape(T, -1)
    if body.shape[1] not in (63, 69):
        raise MotionFormatError(path, "smpl_params_global.body_pose", f"expected (T, 63|69), got {body.shape}")
    poses = np.zeros((T, 72))
    poses[:, :3] = orient.reshape(T, 3)
    poses[:, 3:3 + body.shape[1]] = body
    betas = arr("betas").reshape(-1, arr("betas").shape[-1]).mean(axis=0) if "betas" in g else None
    return clip_from_smpl(poses, transl.reshape(T, 3), fps, betas=betas, source=f"gvhmr:{path.name}",
                          offsets=offsets, height=height, body_model=body_model, up=up, path=path)
