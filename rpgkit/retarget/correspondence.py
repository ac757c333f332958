"""Human joint -> G1 keypoint correspondence and per-subject scaling.

Scaling is done bone by bone: every G1 keypoint target is its parent's target plus the G1 link length
along the human bone's direction (``target_k = target_parent + L_k^G1 * unit(h_k - h_parent)``). The
targets therefore have exactly the G1's proportions, whatever the subject's size or the skeleton's rest
pose, and the IK can reach them. The chain starts at the hip centre, whose path is the human's scaled by
the leg-length ratio (``root_scale``), measured from the ground so feet stay on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from rpgkit.errors import MotionFormatError

# G1 keypoints: name -> (body, offset in the body frame [m]). Tracked points keep their rpgkit names.
KEYPOINTS: dict[str, tuple[str, tuple[float, float, float]]] = {
    "pelvis": ("pelvis", (0.0, 0.0, 0.0)),
    "left_hip_roll_link": ("left_hip_roll_link", (0.0, 0.0, 0.0)),
    "right_hip_roll_link": ("right_hip_roll_link", (0.0, 0.0, 0.0)),
    "left_knee_link": ("left_knee_link", (0.0, 0.0, 0.0)),
    "right_knee_link": ("right_knee_link", (0.0, 0.0, 0.0)),
    "left_ankle_roll_link": ("left_ankle_roll_link", (0.0, 0.0, 0.0)),
    "right_ankle_roll_link": ("right_ankle_roll_link", (0.0, 0.0, 0.0)),
    "left_toe": ("left_ankle_roll_link", (0.12, 0.0, -0.03)),
    "right_toe": ("right_ankle_roll_link", (0.12, 0.0, -0.03)),
    "left_shoulder_roll_link": ("left_shoulder_roll_link", (0.0, 0.0, 0.0)),
    "right_shoulder_roll_link": ("right_shoulder_roll_link", (0.0, 0.0, 0.0)),
    "left_elbow_link": ("left_elbow_link", (0.0, 0.0, 0.0)),
    "right_elbow_link": ("right_elbow_link", (0.0, 0.0, 0.0)),
    "left_hand_link": ("left_elbow_link", (0.25, 0.0, 0.0)),
    "right_hand_link": ("right_elbow_link", (0.25, 0.0, 0.0)),
    "head_link": ("torso_link", (0.0, 0.0, 0.42)),
}
KEYPOINT_NAMES: tuple[str, ...] = tuple(KEYPOINTS)
# Which human joint each keypoint follows (SMPL names; BVH inputs are mapped onto them).
HUMAN_OF: dict[str, str] = {
    "pelvis": "pelvis", "left_hip_roll_link": "left_hip", "right_hip_roll_link": "right_hip",
    "left_knee_link": "left_knee", "right_knee_link": "right_knee", "left_ankle_roll_link": "left_ankle",
    "right_ankle_roll_link": "right_ankle", "left_toe": "left_foot", "right_toe": "right_foot",
    "left_shoulder_roll_link": "left_shoulder", "right_shoulder_roll_link": "right_shoulder",
    "left_elbow_link": "left_elbow", "right_elbow_link": "right_elbow", "left_hand_link": "left_wrist",
    "right_hand_link": "right_wrist", "head_link": "head",
}
# Keypoints that are tracked points of the 27 (scored by the quality report); toes are helpers.
SCORED: tuple[str, ...] = tuple(k for k in KEYPOINT_NAMES if not k.endswith("_toe"))
# Weight group of each keypoint (RetargetConfig.w_<group>).
GROUP: dict[str, str] = {
    "pelvis": "pelvis", "left_hip_roll_link": "legs", "right_hip_roll_link": "legs",
    "left_knee_link": "legs", "right_knee_link": "legs", "left_ankle_roll_link": "feet",
    "right_ankle_roll_link": "feet", "left_toe": "feet", "right_toe": "feet",
    "left_shoulder_roll_link": "arms", "right_shoulder_roll_link": "arms", "left_elbow_link": "arms",
    "right_elbow_link": "arms", "left_hand_link": "hands", "right_hand_link": "hands", "head_link": "head",
}


@dataclass(frozen=True)
class G1Proportions:
    """G1 link lengths [m] measured on the model at zero joint angles."""

    hip_half_width: float
    thigh: float
    shank: float
    foot: float  # ankle -> toe point
    foot_pitch: float  # rest pitch of the ankle -> toe vector [rad], positive = toe below ankle
    ankle_height: float  # ankle origin above the floor with the sole flat
    trunk: float  # hip centre -> shoulder centre
    shoulder_half_width: float
    upper_arm: float
    forearm: float  # elbow -> hand point
    neck: float  # shoulder centre -> head point
    pelvis_above_hips: np.ndarray  # pelvis origin - hip centre, pelvis frame (3,)
    leg: float  # thigh + shank

    @staticmethod
    def of(model: mujoco.MjModel) -> G1Proportions:
        d = mujoco.MjData(model)
        d.qpos[:] = 0
        d.qpos[3] = 1.0
        d.qpos[2] = 1.0
        mujoco.mj_kinematics(model, d)
        p = {k: keypoint_world(model, d, k) for k in KEYPOINT_NAMES}
        hc = 0.5 * (p["left_hip_roll_link"] + p["right_hip_roll_link"])
        sc = 0.5 * (p["left_shoulder_roll_link"] + p["right_shoulder_roll_link"])
        foot = p["left_toe"] - p["left_ankle_roll_link"]
        foot_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == model.body("left_ankle_roll_link").id
                      and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]
        sole = min(d.geom_xpos[g][2] - model.geom_size[g][0] for g in foot_geoms)
        n = np.linalg.norm
        thigh = n(p["left_knee_link"] - p["left_hip_roll_link"])
        shank = n(p["left_ankle_roll_link"] - p["left_knee_link"])
        return G1Proportions(
            hip_half_width=float(n(p["left_hip_roll_link"] - hc)), thigh=float(thigh), shank=float(shank),
            foot=float(n(foot)), foot_pitch=float(np.arctan2(-foot[2], n(foot[:2]))),
            ankle_height=float(p["left_ankle_roll_link"][2] - sole), trunk=float(n(sc - hc)),
            shoulder_half_width=float(n(p["left_shoulder_roll_link"] - sc)),
            upper_arm=float(n(p["left_elbow_link"] - p["left_shoulder_roll_link"])),
            forearm=float(n(p["left_hand_link"] - p["left_elbow_link"])),
            neck=float(n(p["head_link"] - sc)), pelvis_above_hips=p["pelvis"] - hc, leg=float(thigh + shank),
        )


def keypoint_world(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    body, off = KEYPOINTS[name]
    b = model.body(body).id
    return data.xpos[b] + data.xmat[b].reshape(3, 3) @ np.asarray(off)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def frame_from_axes(y_hint: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    """Rotation matrices (T, 3, 3) with y along ``y_hint`` and z as close to ``z_hint`` as possible."""
    y = _unit(y_hint)
    z = _unit(z_hint - np.sum(z_hint * y, axis=-1, keepdims=True) * y)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


@dataclass(frozen=True)
class Targets:
    """Per-frame IK targets in the G1's scale. (T, K, 3) positions in ``KEYPOINT_NAMES`` order."""

    pos: np.ndarray
    pelvis_rot: np.ndarray  # (T, 3, 3)
    torso_rot: np.ndarray  # (T, 3, 3)
    root_scale: float
    ground_z: float  # human ankle ground level [m]
    has_toes: bool


REQUIRED_HUMAN = ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
                  "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
                  "head")


def human_ground(joints: dict[str, np.ndarray]) -> tuple[float, float]:
    """Ground levels of the human's ankles and toes [m]: the 5th percentile of their lowest heights."""
    ankle = np.minimum(joints["left_ankle"][:, 2], joints["right_ankle"][:, 2])
    ga = float(np.percentile(ankle, 5))
    if "left_foot" in joints:
        toe = np.minimum(joints["left_foot"][:, 2], joints["right_foot"][:, 2])
        return ga, float(np.percentile(toe, 5))
    return ga, ga


def build_targets(joints: dict[str, np.ndarray], g1p: G1Proportions, foot_rest_pitch: np.ndarray | None = None
                  ) -> Targets:
    """G1 keypoint targets from human joint paths (name -> (T, 3), z-up metres).

    ``foot_rest_pitch`` (2,) is the human foot's pitch when flat (left, right) [rad]; it maps the human
    foot angle onto the G1's (the ankle->toe vectors of the two differ at rest).
    """
    missing = [n for n in REQUIRED_HUMAN if n not in joints]
    if missing:
        raise MotionFormatError("<human clip>", "joint_names", f"retargeting needs joints {missing} "
                                f"(has {sorted(joints)})")
    J = joints
    T = J["pelvis"].shape[0]
    n = np.linalg.norm
    g_ankle, _ = human_ground(J)
    hc_h = 0.5 * (J["left_hip"] + J["right_hip"])
    human_leg = np.median(n(J["left_knee"] - J["left_hip"], axis=1) + n(J["left_ankle"] - J["left_knee"], axis=1)
                          + n(J["right_knee"] - J["right_hip"], axis=1)
                          + n(J["right_ankle"] - J["right_knee"], axis=1)) / 2
    s = g1p.leg / human_leg
    hc = hc_h * s
    hc[:, 2] = g1p.ankle_height + (hc_h[:, 2] - g_ankle) * s
    out = {}
    sc_h = 0.5 * (J["left_shoulder"] + J["right_shoulder"])
    lateral_hips = _unit(J["left_hip"] - J["right_hip"])
    lateral_sh = _unit(J["left_shoulder"] - J["right_shoulder"])
    out["left_hip_roll_link"] = hc + g1p.hip_half_width * lateral_hips
    out["right_hip_roll_link"] = hc - g1p.hip_half_width * lateral_hips
    sc = hc + g1p.trunk * _unit(sc_h - hc_h)
    pelvis_rot = frame_from_axes(lateral_hips, sc_h - hc_h)
    spine_base = J.get("spine1", hc_h)
    torso_up = J.get("neck", sc_h) - spine_base
    torso_rot = frame_from_axes(lateral_sh, torso_up)
    out["pelvis"] = hc + pelvis_rot @ g1p.pelvis_above_hips
    out["left_shoulder_roll_link"] = sc + g1p.shoulder_half_width * lateral_sh
    out["right_shoulder_roll_link"] = sc - g1p.shoulder_half_width * lateral_sh
    out["head_link"] = sc + g1p.neck * _unit(J["head"] - sc_h)
    has_toes = "left_foot" in J and "right_foot" in J
    for i, side in enumerate(("left", "right")):
        hip = out[f"{side}_hip_roll_link"]
        knee = hip + g1p.thigh * _unit(J[f"{side}_knee"] - J[f"{side}_hip"])
        ankle = knee + g1p.shank * _unit(J[f"{side}_ankle"] - J[f"{side}_knee"])
        out[f"{side}_knee_link"], out[f"{side}_ankle_roll_link"] = knee, ankle
        if has_toes:
            f = J[f"{side}_foot"] - J[f"{side}_ankle"]
            yaw = np.arctan2(f[:, 1], f[:, 0])
            pitch = np.arctan2(-f[:, 2], n(f[:, :2], axis=1))
            rest = 0.0 if foot_rest_pitch is None else foot_rest_pitch[i]
            pitch = pitch - rest + g1p.foot_pitch
        else:  # no toe joint: the foot points where the pelvis faces, flat
            fwd = pelvis_rot[:, :, 0]
            yaw, pitch = np.arctan2(fwd[:, 1], fwd[:, 0]), np.full(T, g1p.foot_pitch)
        out[f"{side}_toe"] = ankle + g1p.foot * np.stack(
            [np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)], axis=1)
        sh = out[f"{side}_shoulder_roll_link"]
        elbow = sh + g1p.upper_arm * _unit(J[f"{side}_elbow"] - J[f"{side}_shoulder"])
        out[f"{side}_elbow_link"] = elbow
        out[f"{side}_hand_link"] = elbow + g1p.forearm * _unit(J[f"{side}_wrist"] - J[f"{side}_elbow"])
    pos = np.stack([out[k] for k in KEYPOINT_NAMES], axis=1)
    return Targets(pos=pos, pelvis_rot=pelvis_rot, torso_rot=torso_rot, root_scale=float(s), ground_z=g_ankle,
                   has_toes=has_toes)
