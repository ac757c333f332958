"""World grounding: gravity-aligned z-up frame, ground plane, foot contacts, vertical correction.

The camera is static but its tilt is unknown. Feet that stand still rest on the floor, so the ankles
of standing feet, collected over the clip, lie on a plane parallel to the ground: when they spread in
two directions the plane's normal is "up"; when they spread along one line (side steps) up is made
perpendicular to that line; when the person never moves, the camera is assumed level (image "up" is
world up). The world frame is then z up, x horizontal pointing from the person towards the camera (a
person facing the camera faces +x), origin on the ground below the first frame's pelvis.

After the rotation, foot contacts (a foot slower than ``contact_speed`` with its sole lower than
``contact_height``) pin the vertical: on contact frames the root is shifted so the lowest contacting
sole is at z = 0, and between contacts the shift is interpolated, so flight phases keep the image's
vertical motion (a jump still goes up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpgkit.human import smpl
from rpgkit.video.temporal import finite_difference, lowpass

_J = {n: i for i, n in enumerate(smpl.JOINT_NAMES)}
FEET = ((_J["left_ankle"], _J["left_foot"]), (_J["right_ankle"], _J["right_foot"]))
SOLE_BELOW_FOOT_JOINT = 0.02  # m at 1.66 m stature: the sole under SMPL's toe-ball joint


@dataclass(frozen=True)
class Grounding:
    """``p_world = rotation @ p_cam + offset``; ``up_source`` says which cue fixed gravity."""

    rotation: np.ndarray  # (3, 3) world-from-camera
    offset: np.ndarray  # (3,)
    up_source: str  # "ground plane" | "step line" | "level camera"

    def to_world(self, p_cam: np.ndarray) -> np.ndarray:
        return p_cam @ self.rotation.T + self.offset

    def to_camera(self, p_world: np.ndarray) -> np.ndarray:
        return (p_world - self.offset) @ self.rotation


def sole_heights(joints: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(T, 2) height of each foot's sole [m] along world z, from the ankle and toe-ball joints.

    The sole is ``SOLE_BELOW_FOOT_JOINT`` (scaled to the skeleton) under the toe-ball joint and, at the
    heel, the rest-pose ankle-to-sole height under the ankle; the lower of the two touches first.
    """
    rest = smpl.rest_joints(offsets)
    scale = smpl.stature(offsets) / 1.66
    toe_h = SOLE_BELOW_FOOT_JOINT * scale
    out = []
    for ankle, foot in FEET:
        ankle_h = rest[ankle, 2] - rest[foot, 2] + toe_h
        out.append(np.minimum(joints[:, ankle, 2] - ankle_h, joints[:, foot, 2] - toe_h))
    return np.stack(out, axis=1)


def _foot_speed(joints: np.ndarray, fps: float) -> np.ndarray:
    """(T, 2) speed of each foot's ankle [m/s]."""
    ankles = joints[:, [FEET[0][0], FEET[1][0]]]
    return np.linalg.norm(finite_difference(ankles, fps), axis=-1)


def estimate_grounding(joints_cam: np.ndarray, fps: float, offsets: np.ndarray,
                       contact_speed: float = 0.3, min_spread_m: float = 0.15) -> Grounding:
    """Gravity and floor from the feet of a camera-frame joint track ``(T, 24, 3)`` (see module doc)."""
    speed = _foot_speed(joints_cam, fps)
    ankles = joints_cam[:, [FEET[0][0], FEET[1][0]]]
    still = speed < contact_speed
    pts = ankles[still]
    up0 = np.array([0.0, -1.0, 0.0])  # image up
    up, source = up0, "level camera"
    if len(pts) >= 10:
        c = pts - pts.mean(axis=0)
        _, s, vt = np.linalg.svd(c, full_matrices=False)
        std = s / np.sqrt(len(pts))
        if std[1] > min_spread_m:
            up, source = vt[2], "ground plane"
        elif std[0] > min_spread_m:
            line = vt[0]
            up, source = up0 - np.dot(up0, line) * line, "step line"
    up = up / np.linalg.norm(up)
    if np.dot(up, up0) < 0:
        up = -up
    if np.dot(up, up0) < np.cos(np.deg2rad(45)):  # an implausible tilt: trust the level camera
        up, source = up0, "level camera"
    toward_cam = np.array([0.0, 0.0, -1.0])
    x = toward_cam - np.dot(toward_cam, up) * up
    x /= np.linalg.norm(x)
    y = np.cross(up, x)
    R = np.stack([x, y, up])
    world = joints_cam @ R.T
    soles = sole_heights(world, offsets)
    floor = np.median(soles[still]) if still.any() else np.min(soles)
    pelvis0 = world[0, 0]
    offset = -np.array([pelvis0[0], pelvis0[1], floor])
    return Grounding(R, offset, source)


def image_contacts(image_xy: np.ndarray, fps: float, max_speed: float = 0.2,
                   cutoff_hz: float = 6.0) -> np.ndarray:
    """(T, 2) feet that stand still in the image (the camera is static), from BlazePose landmarks.

    A foot stands when its ankle, heel and toe landmarks all move slower than ``max_speed`` body
    heights per second (body height = median shoulder-to-ankle distance in pixels). The image plane is
    where monocular estimates are most precise, unlike depth.
    """
    from rpgkit.video.pose import LM

    img = lowpass(image_xy, fps, cutoff_hz)
    body_px = np.nanmedian(np.linalg.norm(img[:, LM["left_shoulder"]] - img[:, LM["left_ankle"]], axis=-1))
    out = []
    for side in ("left", "right"):
        ids = [LM[f"{side}_{n}"] for n in ("ankle", "heel", "foot_index")]
        speed = np.linalg.norm(finite_difference(img[:, ids], fps), axis=-1).max(axis=-1)
        out.append(speed / max(body_px, 1.0) < max_speed)
    return np.stack(out, axis=1)


@dataclass(frozen=True)
class Contacts:
    contact: np.ndarray  # (T, 2) bool, left/right foot on the ground
    shift: np.ndarray  # (T, 3) correction applied to the root [m]
    raw_sole_z: np.ndarray  # (T, 2) sole heights before the correction [m]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True in a 1-D mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def pin_feet(joints: np.ndarray, offsets: np.ndarray, fps: float, standing: np.ndarray,
             contact_height: float = 0.08, cutoff_hz: float = 3.0) -> Contacts:
    """Root shift (T, 3) that keeps standing feet on the floor and in place.

    ``standing (T, 2)`` says which feet do not move (:func:`image_contacts`); of those, a foot is in
    contact when its sole is within ``contact_height`` of the lower sole. On contact frames the shift
    puts the lowest contacting sole at z = 0 and holds each contacting foot at its position over the
    contact (median), so a planted foot does not slide with depth noise. Between contacts the shift is
    interpolated and the whole shift is low-passed (zero lag), so flight keeps the image's motion.
    """
    soles = sole_heights(joints, offsets)
    contact = standing & (soles - np.min(soles, axis=1, keepdims=True) < contact_height)
    T = joints.shape[0]
    feet_xy = np.stack([0.5 * (joints[:, a, :2] + joints[:, f, :2]) for a, f in FEET], axis=1)  # (T, 2, 2)
    pull_xy = np.zeros((T, 2, 2))
    for foot in range(2):
        for a, b in _runs(contact[:, foot]):
            pull_xy[a:b, foot] = np.median(feet_xy[a:b, foot], axis=0) - feet_xy[a:b, foot]
    n = contact.sum(axis=1)
    has = n > 0
    t = np.arange(T)
    shift = np.zeros((T, 3))
    if has.any():
        xy = (pull_xy * contact[..., None]).sum(axis=1)[has] / n[has, None]
        lowest = np.where(contact, soles, np.inf).min(axis=1)[has]
        for d, values in ((0, xy[:, 0]), (1, xy[:, 1]), (2, -lowest)):
            shift[:, d] = lowpass(np.interp(t, t[has], values), fps, cutoff_hz)
    else:
        shift[:, 2] = -float(np.median(soles.min(axis=1)))
    return Contacts(contact, shift, soles)


def planted_foot_targets(targets: np.ndarray, joints: np.ndarray, contact: np.ndarray, offsets: np.ndarray,
                         fps: float, cutoff_hz: float = 6.0) -> np.ndarray:
    """IK targets ``(T, 24, 3)`` in which each contacting foot stays where it stood, sole on z = 0.

    For every contact of a foot, its ankle and toe-ball targets become their median positions over the
    contact (from the grounded fit ``joints``), lowered so the median sole height is 0; a second IK pass
    then bends the leg instead of letting the foot slide. The change is low-passed (zero lag) so feet
    blend in and out of contact without a jump.
    """
    out = np.array(targets, dtype=np.float64, copy=True)
    soles = sole_heights(joints, offsets)
    delta = np.zeros_like(out)
    for foot, ids in enumerate(FEET):
        for a, b in _runs(contact[:, foot]):
            anchor = np.median(joints[a:b][:, list(ids)], axis=0)  # (2, 3)
            anchor[:, 2] -= np.median(soles[a:b, foot])
            delta[a:b][:, list(ids)] = anchor[None] - out[a:b][:, list(ids)]
    for ids in FEET:
        delta[:, list(ids)] = lowpass(delta[:, list(ids)], fps, cutoff_hz)
    return out + delta
