"""Each metric of rpgkit.eval.metrics on synthetic trajectories with answers known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rpgkit.errors import RpgkitError
from rpgkit.eval import metrics
from rpgkit.eval.sim2sim import Rollout, Schedule
from rpgkit.robot import g1


def test_joint_position_error_is_the_mean_absolute_per_joint_error_in_rad():
    q_ref = np.zeros((10, 23))
    q = q_ref.copy()
    q[:, 0] = 0.3
    q[:, 1] = -0.4  # (0.3 + 0.4) / 23 rad per joint every frame
    assert metrics.joint_position_error(q, q_ref) == pytest.approx(0.7 / 23)
    q[5:] = 0.0  # half the frames perfect
    assert metrics.joint_position_error(q, q_ref) == pytest.approx(0.35 / 23)
    # The PBHC norm is kept under its own name: ||(0.3, 0.4)|| = 0.5 rad on half the frames.
    assert metrics.joint_error_norm(q, q_ref) == pytest.approx(0.25)


def test_joint_velocity_and_acceleration_errors_are_per_second():
    T, dt = 50, 0.02
    t = np.arange(T)
    q_ref = np.zeros((T, 2))
    q = np.zeros((T, 2))
    q[:, 0] = 0.01 * t  # 0.01 rad/frame = 0.5 rad/s on joint 0, 0 on joint 1 -> mean 0.25 rad/s
    assert metrics.joint_velocity_error(q, q_ref, dt) == pytest.approx(0.25)
    assert metrics.joint_acceleration_error(q, q_ref, dt) == pytest.approx(0.0, abs=1e-9)
    q[:, 1] = 0.5 * 0.002 * t**2  # 0.002 rad/frame^2 = 5 rad/s^2 on joint 1 -> mean 2.5 rad/s^2
    assert metrics.joint_acceleration_error(q, q_ref, dt) == pytest.approx(2.5)
    # A constant offset changes position error only.
    assert metrics.joint_velocity_error(q_ref + 1.0, q_ref, dt) == pytest.approx(0.0)
    assert metrics.joint_position_error(q_ref + 1.0, q_ref) == pytest.approx(1.0)


def test_root_errors():
    T, dt = 20, 0.02
    p_ref = np.zeros((T, 3))
    p = p_ref + np.array([0.03, 0.04, 0.0])  # 5 cm off, constant
    assert metrics.root_position_error(p, p_ref) == pytest.approx(0.05)
    assert metrics.root_velocity_error(p, p_ref, dt) == pytest.approx(0.0)
    drift = p_ref.copy()
    drift[:, 0] = 0.002 * np.arange(T)  # 2 mm per frame = 0.1 m/s
    assert metrics.root_velocity_error(drift, p_ref, dt) == pytest.approx(0.1)
    q_ref = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    xyzw = Rotation.from_euler("y", np.full((T, 1), 30.0), degrees=True).as_quat()
    q = xyzw[:, [3, 0, 1, 2]]
    assert metrics.root_rotation_error(q, q_ref) == pytest.approx(30.0)
    assert metrics.root_rotation_error(-q, q_ref) == pytest.approx(30.0)  # double cover


def test_body_errors_global_and_root_relative():
    T, B = 5, 27
    x_ref = np.random.default_rng(0).normal(size=(T, B, 3))
    shifted = x_ref + np.array([0.0, 0.1, 0.0])  # whole body translated by 10 cm
    assert metrics.body_position_error(shifted, x_ref) == pytest.approx(100.0)
    assert metrics.body_position_error(shifted, x_ref, root_relative=True) == pytest.approx(0.0, abs=1e-9)
    bent = x_ref.copy()
    bent[:, 5] += np.array([0.0, 0.0, 0.27])  # one point of 27 off by 27 cm -> 10 mm mean
    assert metrics.body_position_error(bent, x_ref, root_relative=True) == pytest.approx(10.0)


def test_shape_mismatch_is_a_clear_error():
    with pytest.raises(ValueError, match="same shape"):
        metrics.joint_position_error(np.zeros((3, 23)), np.zeros((4, 23)))


def _rollout(q: np.ndarray, switch_time: float, dt: float = 0.02, fell: bool = False) -> Rollout:
    T = q.shape[0]
    return Rollout(dt, 0.001, Schedule((0, 1), (switch_time,)), fell, None,
                   {"time": np.arange(T) * dt, "joint_pos": q})


def test_maccj_is_mean_abs_joint_acceleration_in_the_switch_window():
    dt, T = 0.02, 300
    t = np.arange(T) * dt
    q = np.zeros((T, 2))
    q[:, 0] = 0.5 * 3.0 * t**2  # 3 rad/s^2 on joint 0, 0 on joint 1 -> mean over joints 1.5
    r = _rollout(q, switch_time=3.0)
    assert r.switch_steps == [150]
    assert metrics.transition_smoothness(r) == pytest.approx(1.5)
    # A jerk outside the window does not count; inside it does.
    q2 = np.zeros((T, 1))
    q2[20:, 0] = 1.0  # a step far before the window
    assert metrics.mean_joint_acceleration(q2, dt, center=150) == pytest.approx(0.0)
    q3 = np.zeros((T, 1))
    q3[150:, 0] = 0.0004  # a 0.0004 rad step at the switch: |acc| = 1 rad/s^2 at two steps of 100
    assert metrics.mean_joint_acceleration(q3, dt, center=150) == pytest.approx(2 * 1.0 / 100)


def test_maccj_without_a_reached_switch_is_nan_and_success_rate_counts_falls():
    q = np.zeros((40, 3))
    r = _rollout(q, switch_time=5.0)  # the rollout ends (falls) before the switch
    assert r.switch_steps == []
    assert np.isnan(metrics.transition_smoothness(r))
    rs = [_rollout(q, 0.5, fell=f) for f in (False, True, False, False)]
    rule = metrics.SuccessRule(limit=float("inf"))
    assert metrics.success_rate(rs, rule) == pytest.approx(0.75)


# -- the success rule ---------------------------------------------------------------------------------
HAND = g1.TRACKED_POINT_NAMES.index("right_hand_link")


def _tracked_rollout(T: int, switch_time: float | None = None, dt: float = 0.02) -> Rollout:
    """A rollout whose robot points equal the reference points (random pose), standing at the origin."""
    pts = np.random.default_rng(1).normal(scale=0.3, size=(27, 3)) + [0.0, 0.0, 0.8]
    pts[0] = [0.0, 0.0, 0.8]  # the pelvis
    body = np.tile(pts, (T, 1, 1))
    root = np.tile(pts[0], (T, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    schedule = Schedule((0,)) if switch_time is None else Schedule((0, 1), (switch_time,))
    arrays = {"time": np.arange(T) * dt, "body_pos_w": body, "ref_body_pos_w": body.copy(), "root_pos": root,
              "ref_root_pos": root.copy(), "root_quat": quat, "ref_root_quat": quat.copy()}
    return Rollout(dt, 0.001, schedule, False, None, arrays)


def test_success_needs_the_reference_kept_not_only_no_fall():
    rule = metrics.SuccessRule(limit=0.3, window=0.5)
    r = _tracked_rollout(200)
    assert metrics.outcome(r, rule) == {"success": 1.0, "survived": 1.0, "lost_tracking": 0.0, "fail_time": None,
                                        "max_tracking_error": 0.0}
    # A short lapse (hand 0.5 m off for 0.2 s) passes: its 0.5 s mean is 0.2 m.
    r.arrays["body_pos_w"][50:60, HAND, 0] += 0.5
    assert metrics.outcome(r, rule)["success"] == 1.0
    assert metrics.outcome(r, rule)["max_tracking_error"] == pytest.approx(0.2)  # the windowed mean
    # A lasting one fails when the 0.5 s mean first passes 0.3 m: 16 of 25 steps off by 0.5 m.
    r.arrays["body_pos_w"][100:, HAND, 0] += 0.5
    out = metrics.outcome(r, rule)
    assert out["success"] == 0.0 and out["survived"] == 1.0 and out["lost_tracking"] == 1.0
    assert out["fail_time"] == pytest.approx(r.time[100 + 15])
    # A fall fails the trial at the fall, whatever the tracking; limit inf is the paper's no-fall reading.
    r.fell, r.fall_time = True, 1.0
    assert metrics.outcome(r, rule)["fail_time"] == pytest.approx(1.0)
    r.fell = False
    assert metrics.outcome(r, metrics.SuccessRule(limit=float("inf")))["success"] == 1.0
    assert metrics.success_rate([r, _tracked_rollout(200)], rule) == pytest.approx(0.5)


def test_a_switched_to_clip_is_compared_under_the_robot():
    """After a switch, skill b's reference starts wherever its clip starts; it is re-anchored (yaw + xy)."""
    T, s = 200, 80
    r = _tracked_rollout(T, switch_time=s * 0.02)
    a = r.arrays
    yaw = np.pi / 2
    rot = Rotation.from_euler("z", yaw)
    # b's clip: the same pose turned 90 deg and 2 m away; the robot keeps standing as it is.
    a["ref_body_pos_w"][s:] = rot.apply(a["body_pos_w"][s:].reshape(-1, 3)).reshape(-1, 27, 3) + [2.0, 0.0, 0.0]
    a["ref_root_pos"][s:] = rot.apply(a["root_pos"][s:]) + [2.0, 0.0, 0.0]
    a["ref_root_quat"][s:] = rot.as_quat()[[3, 0, 1, 2]]
    rule = metrics.SuccessRule(limit=0.3, window=0.5, settle=0.5)
    assert r.switch_steps == [s]
    assert metrics.tracking_error(r, rule)[s:].max() == pytest.approx(0.0, abs=1e-9)
    assert metrics.outcome(r, rule)["success"] == 1.0
    # b walks 1 m forward over its clip and the robot stands still: lost.
    a["ref_body_pos_w"][s:, :, 1] += np.linspace(0, 1.0, T - s)[:, None]
    out = metrics.outcome(r, rule)
    assert out["success"] == 0.0 and out["lost_tracking"] == 1.0
    # Before the switch nothing is checked in a transition; right after it, ``settle`` is allowed.
    r2 = _tracked_rollout(T, switch_time=s * 0.02)
    r2.arrays["body_pos_w"][: s + 20, HAND, 2] += 1.0  # off during a and for 0.4 s after the switch
    assert metrics.outcome(r2, rule)["success"] == 1.0
    with pytest.raises(RpgkitError, match="unknown tracked points"):
        metrics.SuccessRule(points=("nose",))
