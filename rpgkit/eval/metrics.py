"""Tracking, transition and smoothness metrics of the RPG paper, as pure functions over trajectories.

All inputs are sampled at the control rate (one row per control step, ``dt`` seconds apart, 50 Hz in
every rpgkit evaluation) and time-aligned: row ``t`` of the robot and of the reference describe the same
instant. Velocities and accelerations are finite differences *per frame* (PBHC ``measure_traj.py`` with
``delta_per_frame=True``), so their units are "per control step".

Joint space (PBHC-compatible: L2 norm over the J-joint vector, mean over frames, x 1e3):

- ``E_mpjpe`` [mrad]          mean_t ||q_t - q*_t||
- ``E_mpjve`` [mrad/frame]    mean_t ||dq_t - dq*_t||,  dq_t = q_{t+1} - q_t
- ``E_mpjae`` [mrad/frame^2]  mean_t ||d2q_t - d2q*_t||, d2q_t = q_{t+2} - 2 q_{t+1} + q_t

Root (pelvis) — PBHC has no exact counterpart, so rpgkit defines them:

- ``E_rootpe`` [mm]           mean_t ||p_t - p*_t|| (world frame, global drift included)
- ``E_rootre`` [deg]          mean_t angle(R*_t^T R_t) (geodesic distance of the orientations)
- ``E_rootve`` [mm/frame]     mean_t ||dp_t - dp*_t||

Bodies (ASAP ``mpjpe_g`` / ``mpjpe_l`` over the 27 tracked points):

- ``E_gmpbpe`` [mm]           mean over t and points of ||x_t,i - x*_t,i||
- ``E_mpbpe`` [mm]            the same after subtracting each frame's root (point 0, the pelvis)

Transitions:

- ``success`` (per rollout) 1.0 when the robot did not fall before the end of the last skill, else 0.0;
  ``E_succ,n^{a->b}`` is its mean over n trials that start skill a and switch to b at seeded random times.
- ``E_maccj`` [rad/s^2]       mean over the window [s-50, s+50) control steps around each switch step s
  and over joints of |q''|, with q'' the second difference divided by dt^2 (the window is cut to the
  recorded steps when a rollout ends or falls early).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

TRACKING_KEYS = ("E_mpjpe", "E_mpjae", "E_mpjve", "E_rootpe", "E_rootre", "E_rootve")
BODY_KEYS = ("E_gmpbpe", "E_mpbpe")
UNITS = {
    "E_mpjpe": "mrad", "E_mpjve": "mrad/frame", "E_mpjae": "mrad/frame^2", "E_rootpe": "mm",
    "E_rootre": "deg", "E_rootve": "mm/frame", "E_gmpbpe": "mm", "E_mpbpe": "mm", "success": "fraction",
    "E_maccj": "rad/s^2",
}
MACCJ_WINDOW = 50  # control steps before and after a switch (the paper's window)


def _check_pair(a: np.ndarray, b: np.ndarray, what: str) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{what}: robot {a.shape} and reference {b.shape} must have the same shape")


def joint_position_error(q: np.ndarray, q_ref: np.ndarray) -> float:
    """E_mpjpe [mrad]: mean over frames of the L2 norm of the joint-angle error. q, q_ref (T, J) [rad]."""
    _check_pair(q, q_ref, "E_mpjpe")
    return float(np.linalg.norm(q - q_ref, axis=-1).mean() * 1e3)


def joint_velocity_error(q: np.ndarray, q_ref: np.ndarray) -> float:
    """E_mpjve [mrad/frame]: per-frame first differences, L2 over joints, mean over frames."""
    _check_pair(q, q_ref, "E_mpjve")
    if q.shape[0] < 2:
        return float("nan")
    return float(np.linalg.norm(np.diff(q, axis=0) - np.diff(q_ref, axis=0), axis=-1).mean() * 1e3)


def joint_acceleration_error(q: np.ndarray, q_ref: np.ndarray) -> float:
    """E_mpjae [mrad/frame^2]: per-frame second differences, L2 over joints, mean over frames."""
    _check_pair(q, q_ref, "E_mpjae")
    if q.shape[0] < 3:
        return float("nan")
    return float(np.linalg.norm(np.diff(q, 2, axis=0) - np.diff(q_ref, 2, axis=0), axis=-1).mean() * 1e3)


def root_position_error(p: np.ndarray, p_ref: np.ndarray) -> float:
    """E_rootpe [mm]: mean distance between robot and reference pelvis positions (T, 3) [m]."""
    _check_pair(p, p_ref, "E_rootpe")
    return float(np.linalg.norm(p - p_ref, axis=-1).mean() * 1e3)


def root_rotation_error(quat: np.ndarray, quat_ref: np.ndarray) -> float:
    """E_rootre [deg]: mean geodesic angle between pelvis orientations (T, 4) wxyz."""
    _check_pair(quat, quat_ref, "E_rootre")
    r = Rotation.from_quat(quat[:, [1, 2, 3, 0]])
    r_ref = Rotation.from_quat(quat_ref[:, [1, 2, 3, 0]])
    return float(np.degrees((r_ref.inv() * r).magnitude()).mean())


def root_velocity_error(p: np.ndarray, p_ref: np.ndarray) -> float:
    """E_rootve [mm/frame]: mean norm of the difference of per-frame pelvis displacements."""
    _check_pair(p, p_ref, "E_rootve")
    if p.shape[0] < 2:
        return float("nan")
    return float(np.linalg.norm(np.diff(p, axis=0) - np.diff(p_ref, axis=0), axis=-1).mean() * 1e3)


def body_position_error(x: np.ndarray, x_ref: np.ndarray, root_relative: bool = False) -> float:
    """E_gmpbpe / E_mpbpe [mm] over tracked points (T, B, 3) [m]; point 0 is the root."""
    _check_pair(x, x_ref, "body position error")
    if root_relative:
        x = x - x[:, :1]
        x_ref = x_ref - x_ref[:, :1]
    return float(np.linalg.norm(x - x_ref, axis=-1).mean() * 1e3)


def tracking_metrics(rollout) -> dict[str, float]:
    """The six Table I metrics plus ``success`` for one rollout (:class:`~rpgkit.eval.sim2sim.Rollout`)."""
    a = rollout.arrays
    q, qr = a["joint_pos"], a["ref_joint_pos"]
    p, pr = a["root_pos"], a["ref_root_pos"]
    return {
        "E_mpjpe": joint_position_error(q, qr),
        "E_mpjae": joint_acceleration_error(q, qr),
        "E_mpjve": joint_velocity_error(q, qr),
        "E_rootpe": root_position_error(p, pr),
        "E_rootre": root_rotation_error(a["root_quat"], a["ref_root_quat"]),
        "E_rootve": root_velocity_error(p, pr),
        "success": 0.0 if rollout.fell else 1.0,
    }


def body_metrics(rollout) -> dict[str, float]:
    """Global and root-relative mean body-point position errors [mm] for one rollout."""
    x, xr = rollout.arrays["body_pos_w"], rollout.arrays["ref_body_pos_w"]
    return {"E_gmpbpe": body_position_error(x, xr), "E_mpbpe": body_position_error(x, xr, root_relative=True)}


def mean_joint_acceleration(q: np.ndarray, dt: float, center: int, window: int = MACCJ_WINDOW) -> float:
    """E_maccj [rad/s^2] of one switch: mean |q''| over joints and steps ``[center-window, center+window)``.

    Args:
        q: (T, J) joint angles [rad] at the control rate.
        dt: control period [s].
        center: control-step index of the switch.
    """
    acc = np.diff(q, 2, axis=0) / dt**2  # acc[t] is centred on step t + 1
    lo = max(center - window - 1, 0)
    hi = min(center + window - 1, acc.shape[0])
    if hi <= lo:
        return float("nan")
    return float(np.abs(acc[lo:hi]).mean())


def transition_smoothness(rollout, window: int = MACCJ_WINDOW) -> float:
    """E_maccj of a rollout: the mean over its switches (NaN when no switch was reached)."""
    vals = [mean_joint_acceleration(rollout.arrays["joint_pos"], rollout.control_dt, s, window)
            for s in rollout.switch_steps]
    vals = [v for v in vals if np.isfinite(v)]
    return float(np.mean(vals)) if vals else float("nan")


def success_rate(rollouts) -> float:
    """E_succ,n: fraction of rollouts that did not fall."""
    rollouts = list(rollouts)
    return float(np.mean([0.0 if r.fell else 1.0 for r in rollouts])) if rollouts else float("nan")
