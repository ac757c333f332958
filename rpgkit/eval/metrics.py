"""Tracking, transition and smoothness metrics of the RPG paper, and the success rule, as pure functions.

All inputs are sampled at the control rate (one row per control step, ``dt`` seconds apart, 50 Hz in
every rpgkit evaluation) and time-aligned: row ``t`` of the robot and of the reference describe the
same instant. Derivatives are finite differences of the recorded positions divided by ``dt`` (robot
and reference alike), so velocities are per second, not per frame. ``docs/eval_metrics.md`` gives
the sources and the reading chosen for each of the paper's unit-less columns.

Table I, joints (J = 23 joints, T frames; "mean per joint" = mean over frames *and* joints):

- ``E_mpjpe`` [rad]      mean_{t,j} |q_tj - q*_tj|
- ``E_mpjve`` [rad/s]    mean_{t,j} |dq_tj - dq*_tj|,   dq_t = (q_{t+1} - q_t) / dt
- ``E_mpjae`` [rad/s^2]  mean_{t,j} |d2q_tj - d2q*_tj|, d2q_t = (q_{t+2} - 2 q_{t+1} + q_t) / dt^2

Table I, root (pelvis); PBHC has no counterpart, rpgkit defines them:

- ``E_rootpe`` [m]       mean_t ||p_t - p*_t|| (world frame, global drift included)
- ``E_rootre`` [deg]     mean_t angle(R*_t^T R_t) (geodesic distance of the orientations)
- ``E_rootve`` [m/s]     mean_t ||dp_t - dp*_t||, dp_t = (p_{t+1} - p_t) / dt

Bodies (ASAP ``mpjpe_g`` / ``mpjpe_l``, PBHC ``E_gmpbpe`` / ``E_mpbpe``, over the 27 tracked points):

- ``E_gmpbpe`` [mm]      mean over t and points of ||x_ti - x*_ti||
- ``E_mpbpe`` [mm]       the same after subtracting each frame's root (point 0, the pelvis) from both

Kept for comparison with PBHC's ``measure_traj.py`` (its ``E_mpjpe``, a norm, not a per-joint mean):

- ``E_jpe_norm`` [rad]   mean_t ||q_t - q*_t||_2 over the joint vector

Outcome of a rollout (:class:`SuccessRule`): it *fails* when the robot falls, or when it loses the
reference: the tracking error ``e_t`` (the largest of the torso's and the four end effectors'
position errors, against the reference re-anchored under the robot where the check starts)
averaged over a trailing ``window`` exceeds ``limit``. Table I checks the whole clip;
Table II checks skill b, from ``settle`` seconds after the switch until b ends.

Transitions:

- ``E_succ,n^{a->b}`` the mean of ``success`` over n trials that start skill a and switch to b at
  seeded random times (``survived``, the paper's "without falling", is in the JSON too).
- ``E_maccj`` [rad/s^2]  mean over the window [s-50, s+50) control steps around each switch step s
  and over joints of |q''|, with q'' the second difference divided by dt^2 (the window is cut to the
  recorded steps when a rollout ends or falls early).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from rpgkit.errors import RpgkitError
from rpgkit.robot import g1

TRACKING_KEYS = ("E_mpjpe", "E_mpjae", "E_mpjve", "E_rootpe", "E_rootre", "E_rootve")  # the paper's order
BODY_KEYS = ("E_gmpbpe", "E_mpbpe")
EXTRA_KEYS = ("E_jpe_norm",)
OUTCOME_KEYS = ("success", "survived", "lost_tracking", "fail_time", "max_tracking_error")
UNITS = {
    "E_mpjpe": "rad", "E_mpjve": "rad/s", "E_mpjae": "rad/s^2", "E_rootpe": "m", "E_rootre": "deg",
    "E_rootve": "m/s", "E_gmpbpe": "mm", "E_mpbpe": "mm", "E_jpe_norm": "rad", "success": "fraction",
    "survived": "fraction", "lost_tracking": "fraction", "fail_time": "s", "max_tracking_error": "m",
    "E_maccj": "rad/s^2",
}
MACCJ_WINDOW = 50  # control steps before and after a switch (the paper's window)
# The points the success rule watches: the training side's anchor and end effectors
# (rpgkit.train EnvConfig.anchor_body / end_effectors, BeyondMimic's termination bodies).
CHECK_POINTS = ("torso_link", "left_ankle_roll_link", "right_ankle_roll_link", "left_hand_link", "right_hand_link")


def _check_pair(a: np.ndarray, b: np.ndarray, what: str) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{what}: robot {a.shape} and reference {b.shape} must have the same shape")


# -- joints -------------------------------------------------------------------------------------------
def joint_position_error(q: np.ndarray, q_ref: np.ndarray) -> float:
    """E_mpjpe [rad]: mean over frames and joints of |q - q*|. q, q_ref (T, J) [rad]."""
    _check_pair(q, q_ref, "E_mpjpe")
    return float(np.abs(q - q_ref).mean())


def joint_velocity_error(q: np.ndarray, q_ref: np.ndarray, dt: float) -> float:
    """E_mpjve [rad/s]: mean over frames and joints of the finite-difference velocity error."""
    _check_pair(q, q_ref, "E_mpjve")
    if q.shape[0] < 2:
        return float("nan")
    return float(np.abs(np.diff(q, axis=0) - np.diff(q_ref, axis=0)).mean() / dt)


def joint_acceleration_error(q: np.ndarray, q_ref: np.ndarray, dt: float) -> float:
    """E_mpjae [rad/s^2]: mean over frames and joints of the second-difference acceleration error."""
    _check_pair(q, q_ref, "E_mpjae")
    if q.shape[0] < 3:
        return float("nan")
    return float(np.abs(np.diff(q, 2, axis=0) - np.diff(q_ref, 2, axis=0)).mean() / dt**2)


def joint_error_norm(q: np.ndarray, q_ref: np.ndarray) -> float:
    """E_jpe_norm [rad]: mean over frames of the L2 norm of the joint-angle error (PBHC's E_mpjpe / 1e3)."""
    _check_pair(q, q_ref, "E_jpe_norm")
    return float(np.linalg.norm(q - q_ref, axis=-1).mean())


# -- root ---------------------------------------------------------------------------------------------
def root_position_error(p: np.ndarray, p_ref: np.ndarray) -> float:
    """E_rootpe [m]: mean distance between robot and reference pelvis positions (T, 3) [m]."""
    _check_pair(p, p_ref, "E_rootpe")
    return float(np.linalg.norm(p - p_ref, axis=-1).mean())


def root_rotation_error(quat: np.ndarray, quat_ref: np.ndarray) -> float:
    """E_rootre [deg]: mean geodesic angle between pelvis orientations (T, 4) wxyz."""
    _check_pair(quat, quat_ref, "E_rootre")
    r = Rotation.from_quat(quat[:, [1, 2, 3, 0]])
    r_ref = Rotation.from_quat(quat_ref[:, [1, 2, 3, 0]])
    return float(np.degrees((r_ref.inv() * r).magnitude()).mean())


def root_velocity_error(p: np.ndarray, p_ref: np.ndarray, dt: float) -> float:
    """E_rootve [m/s]: mean norm of the difference of finite-difference pelvis velocities."""
    _check_pair(p, p_ref, "E_rootve")
    if p.shape[0] < 2:
        return float("nan")
    return float(np.linalg.norm(np.diff(p, axis=0) - np.diff(p_ref, axis=0), axis=-1).mean() / dt)


# -- bodies -------------------------------------------------------------------------------------------
def body_position_error(x: np.ndarray, x_ref: np.ndarray, root_relative: bool = False) -> float:
    """E_gmpbpe / E_mpbpe [mm] over tracked points (T, B, 3) [m]; point 0 is the root."""
    _check_pair(x, x_ref, "body position error")
    if root_relative:
        x = x - x[:, :1]
        x_ref = x_ref - x_ref[:, :1]
    return float(np.linalg.norm(x - x_ref, axis=-1).mean() * 1e3)


# -- the success rule ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class SuccessRule:
    """When a rollout counts as done: no fall, and the reference kept (see the module docstring).

    Attributes:
        limit: the trailing mean of the tracking error over ``window`` may not exceed this [m]
            (``inf`` turns the tracking check off: success = no fall, the paper's reading).
        window: length of the trailing mean [s] (short lapses, e.g. a punch landing late, pass).
        settle: after a switch, the check starts this much later [s] (the robot still carries skill
            a's state when b's reference starts).
        points: tracked-point names whose worst error is ``e_t``.
    """

    limit: float = 0.35
    window: float = 0.5
    settle: float = 0.5
    points: tuple[str, ...] = CHECK_POINTS

    def __post_init__(self) -> None:
        if not self.limit > 0 or self.window <= 0 or self.settle < 0:
            raise RpgkitError(f"success rule: need limit > 0, window > 0, settle >= 0; got limit {self.limit}, "
                              f"window {self.window}, settle {self.settle}")
        unknown = [p for p in self.points if p not in g1.TRACKED_POINT_NAMES]
        if unknown or not self.points:
            raise RpgkitError(f"success rule: unknown tracked points {unknown}; valid: {list(g1.TRACKED_POINT_NAMES)}")


def _yaw(quat_wxyz: np.ndarray) -> float:
    w, x, y, z = quat_wxyz
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def anchored_reference(points_ref: np.ndarray, ref_root_pos: np.ndarray, ref_root_quat: np.ndarray,
                       root_pos: np.ndarray, root_quat: np.ndarray) -> np.ndarray:
    """Reference points (T, P, 3) moved by the yaw + xy offset that puts the reference root under the
    robot's root at row 0 (heights kept): the frame in which a switched-to clip is compared."""
    yaw = _yaw(root_quat) - _yaw(ref_root_quat)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    shift = np.array([*(root_pos[:2] - (rot @ ref_root_pos)[:2]), 0.0])
    return points_ref @ rot.T + shift


def _check_start(rollout, rule: SuccessRule) -> int:
    """Control step where the check of the last segment starts: 0, or ``settle`` after the last switch."""
    if not rollout.switch_steps:
        return 0
    return min(rollout.switch_steps[-1] + round(rule.settle / rollout.control_dt), rollout.num_steps - 1)


def tracking_error(rollout, rule: SuccessRule = SuccessRule()) -> np.ndarray:
    """``e_t`` [m] per control step: the worst position error over ``rule.points``.

    Each segment of the schedule is compared with its reference anchored under the robot (yaw + xy)
    at one step: the first step for the first segment (the robot starts on the reference), and for
    a segment that follows a switch the step where its check starts (``settle`` after the switch:
    the robot still carries skill a's momentum until then)."""
    a = rollout.arrays
    idx = [g1.TRACKED_POINT_NAMES.index(p) for p in rule.points]
    x, xr = a["body_pos_w"][:, idx], a["ref_body_pos_w"][:, idx]
    starts = [0, *rollout.switch_steps, rollout.num_steps]
    err = np.empty(rollout.num_steps)
    for lo, hi in zip(starts[:-1], starts[1:], strict=True):
        if hi <= lo:
            continue
        k = 0 if lo == 0 else min(lo + round(rule.settle / rollout.control_dt), hi - 1)
        ref = anchored_reference(xr[lo:hi], a["ref_root_pos"][k], a["ref_root_quat"][k],
                                 a["root_pos"][k], a["root_quat"][k])
        err[lo:hi] = np.linalg.norm(x[lo:hi] - ref, axis=-1).max(-1)
    return err


def windowed_tracking_error(rollout, rule: SuccessRule = SuccessRule()) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], trailing means of ``e_t`` [m] over ``rule.window``) for the part the rule checks.

    Only the last segment of the schedule is checked (Table I: the clip; Table II: skill b), from
    ``rule.settle`` after its start when it follows a switch; each mean covers a full window of
    checked steps and is stamped with its last step. Empty when the last segment was never reached
    (the robot fell before the switch) or is shorter than the window.
    """
    empty = np.array([]), np.array([])
    if len(rollout.switch_steps) < len(rollout.schedule.switch_times) or "body_pos_w" not in rollout.arrays:
        return empty
    start = _check_start(rollout, rule)
    w = max(round(rule.window / rollout.control_dt), 1)
    seg = tracking_error(rollout, rule)[start:]
    if seg.size < w:
        return empty
    mean = np.convolve(seg, np.ones(w) / w, mode="valid")  # mean[i] covers seg[i : i + w]
    return rollout.arrays["time"][start + w - 1:], mean


def lost_tracking_time(rollout, rule: SuccessRule = SuccessRule()) -> float | None:
    """Time [s] at which the checked segment's reference was lost (None: kept until the rollout ended)."""
    times, mean = windowed_tracking_error(rollout, rule)
    over = np.flatnonzero(mean > rule.limit)
    return None if over.size == 0 else float(times[over[0]])


def outcome(rollout, rule: SuccessRule = SuccessRule()) -> dict[str, float | None]:
    """``success`` (1/0), ``survived`` (no fall), ``lost_tracking`` (1/0), ``fail_time`` [s] (first
    fall or loss, None when the trial succeeded) and ``max_tracking_error`` [m] (the largest windowed
    mean of ``e_t``, the value compared with ``rule.limit``; NaN when nothing was checked)."""
    lost = lost_tracking_time(rollout, rule)
    times = [t for t in (rollout.fall_time if rollout.fell else None, lost) if t is not None]
    _, mean = windowed_tracking_error(rollout, rule)
    return {
        "success": 0.0 if rollout.fell or lost is not None else 1.0,
        "survived": 0.0 if rollout.fell else 1.0,
        "lost_tracking": 0.0 if lost is None else 1.0,
        "fail_time": min(times) if times else None,
        "max_tracking_error": float(mean.max()) if mean.size else float("nan"),
    }


# -- per rollout --------------------------------------------------------------------------------------
def tracking_metrics(rollout, rule: SuccessRule = SuccessRule()) -> dict[str, float | None]:
    """Every Table I metric of one rollout: the paper's six, the body errors, the PBHC norm and the outcome."""
    a, dt = rollout.arrays, rollout.control_dt
    q, qr = a["joint_pos"], a["ref_joint_pos"]
    p, pr = a["root_pos"], a["ref_root_pos"]
    x, xr = a["body_pos_w"], a["ref_body_pos_w"]
    return {
        "E_mpjpe": joint_position_error(q, qr),
        "E_mpjae": joint_acceleration_error(q, qr, dt),
        "E_mpjve": joint_velocity_error(q, qr, dt),
        "E_rootpe": root_position_error(p, pr),
        "E_rootre": root_rotation_error(a["root_quat"], a["ref_root_quat"]),
        "E_rootve": root_velocity_error(p, pr, dt),
        "E_gmpbpe": body_position_error(x, xr),
        "E_mpbpe": body_position_error(x, xr, root_relative=True),
        "E_jpe_norm": joint_error_norm(q, qr),
        **outcome(rollout, rule),
    }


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


def success_rate(rollouts, rule: SuccessRule = SuccessRule()) -> float:
    """E_succ,n: fraction of rollouts that succeeded under ``rule``."""
    rollouts = list(rollouts)
    return float(np.mean([outcome(r, rule)["success"] for r in rollouts])) if rollouts else float("nan")
