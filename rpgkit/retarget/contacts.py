"""Foot contacts: detected on the human (height + speed), then used to pin the G1's stance feet.

A foot is in contact when its ankle or toe is near its ground level and it moves slowly. During a
contact run the G1 foot target is frozen (ankle xy, toe yaw: the run's median), which removes
skating; between runs, the correction ramps linearly from one run's offset to the next so the swing
foot never jumps.
"""

from __future__ import annotations

import numpy as np

from rpgkit.motionlib.feet import clean_mask, runs
from rpgkit.retarget.correspondence import KEYPOINT_NAMES, G1Proportions

__all__ = ["clean_mask", "detect_contacts", "foot_rest_pitch", "pin_stance_feet", "runs"]


def detect_contacts(joints: dict[str, np.ndarray], fps: float, height: float = 0.05, speed: float = 0.45,
                    min_frames: int = 3) -> np.ndarray:
    """Human foot contact (T, 2) booleans (left, right) from ankle/toe height and horizontal speed.

    Heights are measured from each joint's ground level (5th percentile over the clip), so neither the
    skeleton's ankle height nor a floor offset in the file matters.
    """
    out = []
    for side in ("left", "right"):
        pts = [joints[f"{side}_ankle"]] + ([joints[f"{side}_foot"]] if f"{side}_foot" in joints else [])
        low = np.zeros(pts[0].shape[0], dtype=bool)
        vel = np.zeros(pts[0].shape[0])
        for p in pts:
            both = [joints[f"{s}_{'ankle' if p is pts[0] else 'foot'}"][:, 2] for s in ("left", "right")]
            ground = np.percentile(np.minimum(*both), 5)
            low |= p[:, 2] - ground < height
            v = np.linalg.norm(np.gradient(p[:, :2], axis=0), axis=1) * fps
            vel = np.maximum(vel, v)
        out.append(clean_mask(low & (vel < speed), min_frames))
    return np.stack(out, axis=1)


def foot_rest_pitch(joints: dict[str, np.ndarray], contact: np.ndarray) -> np.ndarray | None:
    """Pitch (left, right) [rad] of the human ankle->toe vector when the foot is flat (median in contact)."""
    if "left_foot" not in joints:
        return None
    out = []
    for i, side in enumerate(("left", "right")):
        f = joints[f"{side}_foot"] - joints[f"{side}_ankle"]
        pitch = np.arctan2(-f[:, 2], np.linalg.norm(f[:, :2], axis=1))
        sel = contact[:, i] if contact[:, i].any() else np.ones(len(f), dtype=bool)
        out.append(float(np.median(pitch[sel])))
    return np.array(out)


def pin_stance_feet(pos: np.ndarray, contact: np.ndarray, g1p: G1Proportions) -> np.ndarray:
    """Targets (T, K, 3) with each stance foot frozen flat on the floor and swing corrections ramped.

    Within a contact run the ankle sits at ``g1p.ankle_height`` at the run's median xy and the toe at the
    run's median yaw, flat. Outside runs, the ankle/toe get the offset interpolated between the runs
    around them, so the swing foot leaves and lands exactly where the stance foot is.
    """
    out = pos.copy()
    T = pos.shape[0]
    for i, side in enumerate(("left", "right")):
        ka, kt = KEYPOINT_NAMES.index(f"{side}_ankle_roll_link"), KEYPOINT_NAMES.index(f"{side}_toe")
        delta_a = np.full((T, 3), np.nan)
        delta_t = np.full((T, 3), np.nan)
        for a, b in runs(contact[:, i]):
            ankle = np.median(pos[a:b, ka], axis=0)
            ankle[2] = g1p.ankle_height
            f = np.median(pos[a:b, kt] - pos[a:b, ka], axis=0)
            yaw = np.arctan2(f[1], f[0])
            horiz = g1p.foot * np.cos(g1p.foot_pitch)
            toe = ankle + np.array([horiz * np.cos(yaw), horiz * np.sin(yaw), -g1p.foot * np.sin(g1p.foot_pitch)])
            delta_a[a:b] = ankle - pos[a:b, ka]
            delta_t[a:b] = toe - pos[a:b, kt]
        for delta, k in ((delta_a, ka), (delta_t, kt)):
            known = ~np.isnan(delta[:, 0])
            if not known.any():
                continue
            t = np.arange(T)
            ramp = np.stack([np.interp(t, t[known], delta[known, c]) for c in range(3)], axis=1)
            out[:, k] += ramp  # swing: the correction fades from one run's to the next run's
        # No swing target below the flat-foot height.
        out[:, ka, 2] = np.maximum(out[:, ka, 2], g1p.ankle_height)
        out[:, kt, 2] = np.maximum(out[:, kt, 2], g1p.ankle_height - g1p.foot * np.sin(g1p.foot_pitch))
    return out
