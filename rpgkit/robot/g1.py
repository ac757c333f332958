"""Unitree G1 facts: joint and body order, limits, gains, default poses, tracked points.

Sources: the G1 URDF shipped by ``example-robot-data`` (geometry, inertia, position limits) and the
ASAP/PBHC robot configs (23-DOF order, training effort/velocity limits, PD gains, default pose,
extended bodies). See ``../shared/docs/anchors/training.md`` section 1.
"""

from __future__ import annotations

import numpy as np

from rpgkit.errors import RpgkitError

VARIANTS = ("g1_23dof", "g1_29dof")

# 29-DOF order of the URDF (and of Unitree's motor indices). Names end in ``_joint``.
_LEG = ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
_WAIST = ("waist_yaw", "waist_roll", "waist_pitch")
_ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")
_WRIST = ("wrist_roll", "wrist_pitch", "wrist_yaw")

JOINT_NAMES_29: tuple[str, ...] = (
    *(f"left_{j}_joint" for j in _LEG),
    *(f"right_{j}_joint" for j in _LEG),
    *(f"{j}_joint" for j in _WAIST),
    *(f"left_{j}_joint" for j in _ARM + _WRIST),
    *(f"right_{j}_joint" for j in _ARM + _WRIST),
)
WRIST_JOINT_NAMES: tuple[str, ...] = tuple(
    f"{side}_{j}_joint" for side in ("left", "right") for j in _WRIST
)
# ASAP/PBHC 23-DOF order: the 29-DOF order with the six wrist joints removed.
JOINT_NAMES_23: tuple[str, ...] = tuple(j for j in JOINT_NAMES_29 if j not in WRIST_JOINT_NAMES)
# Index of each 23-DOF joint in the 29-DOF vector (PBHC ``dof_idx_23_to_29``).
DOF_IDX_23_TO_29: tuple[int, ...] = tuple(JOINT_NAMES_29.index(j) for j in JOINT_NAMES_23)

# The 24 rigid bodies of the ASAP/PBHC 23-DOF model, in their order.
BODY_NAMES_24: tuple[str, ...] = (
    "pelvis",
    *(f"left_{j}_link" for j in _LEG),
    *(f"right_{j}_link" for j in _LEG),
    "waist_yaw_link",
    "waist_roll_link",
    "torso_link",
    *(f"left_{j}_link" for j in _ARM),
    *(f"right_{j}_link" for j in _ARM),
)
# Extended (virtual) bodies: name -> (parent body, offset in the parent frame, m).
EXTENDED_BODIES: dict[str, tuple[str, tuple[float, float, float]]] = {
    "left_hand_link": ("left_elbow_link", (0.25, 0.0, 0.0)),
    "right_hand_link": ("right_elbow_link", (0.25, 0.0, 0.0)),
    "head_link": ("torso_link", (0.0, 0.0, 0.42)),
}
# 27 tracked points = 24 bodies + 2 hands + head (81 values in the observation).
TRACKED_POINT_NAMES: tuple[str, ...] = (*BODY_NAMES_24, *EXTENDED_BODIES)
FEET_BODY_NAMES: tuple[str, str] = ("left_ankle_roll_link", "right_ankle_roll_link")
HAND_HEAD_POINT_NAMES: tuple[str, ...] = ("left_hand_link", "right_hand_link", "head_link")

# Upper/lower split used by the gate: lower = legs + waist (15), upper = arms (8).
LOWER_BODY_JOINTS_23: tuple[str, ...] = JOINT_NAMES_23[:15]
UPPER_BODY_JOINTS_23: tuple[str, ...] = JOINT_NAMES_23[15:]
# Body-point split (ASAP ``lower_body_link`` 16 / ``upper_body_link`` 11).
LOWER_BODY_POINTS: tuple[str, ...] = BODY_NAMES_24[:16]
UPPER_BODY_POINTS: tuple[str, ...] = (*BODY_NAMES_24[16:], *EXTENDED_BODIES)


def _per_joint(table: dict[str, float], names: tuple[str, ...], what: str) -> np.ndarray:
    """Look each joint up in ``table`` by the longest matching key (``knee`` < ``left_knee``)."""
    out = np.empty(len(names))
    for i, name in enumerate(names):
        keys = [k for k in table if k in name]
        if not keys:
            raise RpgkitError(f"no {what} for joint {name!r}; table keys: {sorted(table)}")
        out[i] = table[max(keys, key=len)]
    return out


# PD gain presets, kp [N m/rad] and kd [N m s/rad] by joint-name key.
GAIN_PRESETS: dict[str, tuple[dict[str, float], dict[str, float]]] = {
    # ASAP g1_29dof_anneal_23dof.yaml (+ wrists of sim2real g1_29dof_hist.yaml)
    "asap": (
        {"hip": 100, "knee": 200, "ankle_pitch": 20, "ankle_roll": 20, "waist": 400,
         "shoulder_pitch": 90, "shoulder_roll": 60, "shoulder_yaw": 20, "elbow": 60, "wrist": 4},
        {"hip": 2.5, "knee": 5.0, "ankle_pitch": 0.2, "ankle_roll": 0.1, "waist": 5.0,
         "shoulder_pitch": 2.0, "shoulder_roll": 1.0, "shoulder_yaw": 0.4, "elbow": 1.0, "wrist": 0.2},
    ),
    # PBHC g1_23dof_lock_wrist.yaml (wrists held with locked_kp 40 / locked_kd 1)
    "pbhc": (
        {"hip": 100, "knee": 150, "ankle": 40, "waist": 400, "shoulder": 100, "shoulder_yaw": 50,
         "elbow": 50, "wrist": 40},
        {"hip": 2.0, "knee": 4.0, "ankle": 2.0, "waist": 5.0, "shoulder": 2.0, "elbow": 2.0, "wrist": 1.0},
    ),
    # A stiff hold for bring-up and model tests. With no balance controller a PD-only stance is an
    # inverted pendulum on a compliant joint chain: it stays up only when the leg stiffness is well
    # above m g h ~ 33 kg * 9.81 m/s^2 * 0.7 m ~ 226 N m/rad (measured: ankles at 300 tip over, 500 stand).
    # The training presets (ankle kp 20-40) rely on the policy to balance.
    "hold": (
        {"hip": 300, "knee": 300, "ankle": 500, "waist": 400, "shoulder": 60, "elbow": 40, "wrist": 20},
        {"hip": 5.0, "knee": 6.0, "ankle": 5.0, "waist": 5.0, "shoulder": 2.0, "elbow": 1.0, "wrist": 0.5},
    ),
}

# Reflected rotor inertia [kg m^2] per actuator class (BeyondMimic/mjlab G1 constants).
_ARMATURE = {
    "hip_pitch": 0.010178, "hip_yaw": 0.010178, "waist_yaw": 0.010178,
    "hip_roll": 0.025102, "knee": 0.025102,
    "shoulder": 0.003610, "elbow": 0.003610, "wrist_roll": 0.003610,
    "ankle": 0.007219, "waist_roll": 0.007219, "waist_pitch": 0.007219,
    "wrist_pitch": 0.004250, "wrist_yaw": 0.004250,
}

# Training effort [N m] and velocity [rad/s] limits (ASAP values; PBHC differs only at hip_roll).
_EFFORT = {"hip": 88, "hip_roll": 88, "knee": 139, "ankle": 50, "waist_yaw": 88, "waist": 50,
           "shoulder": 25, "elbow": 25, "wrist_roll": 25, "wrist": 5}
_VELOCITY = {"hip": 32, "knee": 20, "ankle": 37, "waist": 37, "waist_yaw": 32, "shoulder": 37,
             "elbow": 37, "wrist_roll": 37, "wrist": 22}

# Default standing poses (the PD target when the action is 0), rad.
_LEG_DEFAULT = {"hip_pitch": -0.1, "hip_roll": 0.0, "hip_yaw": 0.0, "knee": 0.3,
                "ankle_pitch": -0.2, "ankle_roll": 0.0}
DEFAULT_POSE_PRESETS: dict[str, dict[str, float]] = {
    "asap": {**_LEG_DEFAULT, "waist": 0.0, "shoulder": 0.0, "elbow": 0.0, "wrist": 0.0},
    "pbhc": {**_LEG_DEFAULT, "waist": 0.0, "shoulder_pitch": 0.2, "left_shoulder_roll": 0.2,
             "right_shoulder_roll": -0.2, "shoulder_yaw": 0.0, "elbow": 0.9, "wrist": 0.0},
}
DEFAULT_ROOT_HEIGHT = 0.8  # m, ASAP/PBHC ``init_state.pos``
ACTION_SCALE = 0.25  # rad per unit action, ASAP/PBHC


def armature(names: tuple[str, ...]) -> np.ndarray:
    return _per_joint(_ARMATURE, names, "armature")


def effort_limit(names: tuple[str, ...]) -> np.ndarray:
    return _per_joint(_EFFORT, names, "effort limit")


def velocity_limit(names: tuple[str, ...]) -> np.ndarray:
    return _per_joint(_VELOCITY, names, "velocity limit")


def gains(preset: str, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    if preset not in GAIN_PRESETS:
        raise RpgkitError(f"unknown gain preset {preset!r}; valid presets: {sorted(GAIN_PRESETS)}")
    kp, kd = GAIN_PRESETS[preset]
    return _per_joint(kp, names, "kp"), _per_joint(kd, names, "kd")


def default_pose(preset: str, names: tuple[str, ...]) -> np.ndarray:
    if preset not in DEFAULT_POSE_PRESETS:
        raise RpgkitError(
            f"unknown default pose preset {preset!r}; valid presets: {sorted(DEFAULT_POSE_PRESETS)}"
        )
    return _per_joint(DEFAULT_POSE_PRESETS[preset], names, "default position")


def joint_names(variant: str) -> tuple[str, ...]:
    check_variant(variant)
    return JOINT_NAMES_23 if variant == "g1_23dof" else JOINT_NAMES_29


def check_variant(variant: str) -> None:
    if variant not in VARIANTS:
        raise RpgkitError(f"unknown robot variant {variant!r}; valid variants: {list(VARIANTS)}")
