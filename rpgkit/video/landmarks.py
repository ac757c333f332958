"""BlazePose-33 landmarks -> the 24 SMPL joint positions, as one linear map.

Every SMPL joint is a fixed weighted sum of landmarks (``SMPL_FROM_LANDMARKS``, rows sum to 1), so the
map is exact under translation, vectorized over frames, and works on world points (m) and image points
(px) alike. Joints MediaPipe sees directly (hips, knees, ankles, shoulders, elbows, wrists) copy them;
the others are placed along the torso axis from the hip midpoint ``H`` to the shoulder midpoint ``S``
at the heights they have in rpgkit's built-in SMPL rest skeleton (``rpgkit.human.smpl``: pelvis at
``H + 0.12 (S - H)``, spine1/2/3 at 0.27/0.49/0.60, the neck base at 1.19), each collar at its rest
height and 48 % of the way out to its shoulder, the head joint between the neck base and the ears, the
SMPL foot joint (ball of the foot) 70 % from ankle to toe tip, the SMPL hand joint 80 % from wrist to
the index/pinky knuckles.
"""

from __future__ import annotations

import numpy as np

from rpgkit.human import smpl
from rpgkit.video.pose import LM

SMPL_JOINTS = smpl.JOINT_NAMES


def _rest_fractions() -> tuple[dict[str, float], float, float]:
    """Heights of the axial joints along H -> S, and the collars' height and outward fraction."""
    p = smpl.rest_joints(smpl.BUILTIN_OFFSETS_ZUP)
    ix = SMPL_JOINTS.index
    zh, zs = p[ix("left_hip"), 2], p[ix("left_shoulder"), 2]
    torso = {n: float((p[ix(n), 2] - zh) / (zs - zh)) for n in ("pelvis", "spine1", "spine2", "spine3", "neck")}
    collar_height = float((p[ix("left_collar"), 2] - zh) / (zs - zh))
    collar_out = float(p[ix("left_collar"), 0] / p[ix("left_shoulder"), 0])
    return torso, collar_height, collar_out


_TORSO_FRACTION, _THORAX_FRACTION, _COLLAR_FRACTION = _rest_fractions()
_HEAD_EAR_WEIGHT = 0.6  # head joint = 0.6 * ear midpoint + 0.4 * neck base
_FOOT_FRACTION = 0.7  # ankle -> foot_index
_HAND_FRACTION = 0.8  # wrist -> knuckle midpoint


def _build_map() -> np.ndarray:
    W = np.zeros((len(SMPL_JOINTS), len(LM)))

    def mid(*names: str) -> np.ndarray:
        v = np.zeros(len(LM))
        for n in names:
            v[LM[n]] += 1.0 / len(names)
        return v

    H, S = mid("left_hip", "right_hip"), mid("left_shoulder", "right_shoulder")
    rows = {name: H + f * (S - H) for name, f in _TORSO_FRACTION.items()}
    thorax = H + _THORAX_FRACTION * (S - H)
    rows["head"] = _HEAD_EAR_WEIGHT * mid("left_ear", "right_ear") + (1 - _HEAD_EAR_WEIGHT) * rows["neck"]
    for side in ("left", "right"):
        for j in ("hip", "knee", "ankle", "shoulder", "elbow", "wrist"):
            rows[f"{side}_{j}"] = mid(f"{side}_{j}")
        rows[f"{side}_collar"] = thorax + _COLLAR_FRACTION * (mid(f"{side}_shoulder") - thorax)
        ankle = mid(f"{side}_ankle")
        rows[f"{side}_foot"] = ankle + _FOOT_FRACTION * (mid(f"{side}_foot_index") - ankle)
        wrist = mid(f"{side}_wrist")
        rows[f"{side}_hand"] = wrist + _HAND_FRACTION * (mid(f"{side}_index", f"{side}_pinky") - wrist)
    for i, name in enumerate(SMPL_JOINTS):
        W[i] = rows[name]
    return W


SMPL_FROM_LANDMARKS: np.ndarray = _build_map()  # (24, 33), rows sum to 1
# Landmarks each SMPL joint depends on: its confidence is the least visible of them.
LANDMARK_SUPPORT = np.abs(SMPL_FROM_LANDMARKS) > 1e-9
# SMPL joints that are a single landmark (used for the 2D reprojection error).
DIRECT_JOINTS: dict[int, int] = {
    i: int(np.flatnonzero(LANDMARK_SUPPORT[i])[0]) for i in range(len(SMPL_JOINTS)) if LANDMARK_SUPPORT[i].sum() == 1
}


def smpl_joints_from_landmarks(points: np.ndarray) -> np.ndarray:
    """``points (..., 33, D)`` (world metres or image pixels) -> SMPL joints ``(..., 24, D)``."""
    return np.einsum("jl,...ld->...jd", SMPL_FROM_LANDMARKS, points)


def smpl_confidence(visibility: np.ndarray) -> np.ndarray:
    """``visibility (..., 33)`` -> per-SMPL-joint confidence ``(..., 24)``: min over supporting landmarks."""
    v = np.where(LANDMARK_SUPPORT, visibility[..., None, :], np.inf)
    return np.min(v, axis=-1)
