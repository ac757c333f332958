"""Each metric of rpgkit.eval.metrics on synthetic trajectories with answers known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rpgkit.eval import metrics
from rpgkit.eval.sim2sim import Rollout, Schedule


def test_joint_position_error_is_mean_l2_norm_in_mrad():
    q_ref = np.zeros((10, 23))
    q = q_ref.copy()
    q[:, 0] = 0.3
    q[:, 1] = 0.4  # ||(0.3, 0.4)|| = 0.5 rad every frame
    assert metrics.joint_position_error(q, q_ref) == pytest.approx(500.0)
    q[5:] = 0.0  # half the frames perfect -> mean 0.25 rad
    assert metrics.joint_position_error(q, q_ref) == pytest.approx(250.0)


def test_joint_velocity_and_acceleration_errors_use_per_frame_differences():
    T = 50
    t = np.arange(T)
    q_ref = np.zeros((T, 2))
    q = np.zeros((T, 2))
    q[:, 0] = 0.01 * t  # constant 0.01 rad/frame ramp: velocity error 10 mrad/frame, no acceleration
    assert metrics.joint_velocity_error(q, q_ref) == pytest.approx(10.0)
    assert metrics.joint_acceleration_error(q, q_ref) == pytest.approx(0.0, abs=1e-9)
    q[:, 1] = 0.5 * 0.002 * t**2  # second difference 0.002 rad/frame^2 -> 2 mrad/frame^2
    assert metrics.joint_acceleration_error(q, q_ref) == pytest.approx(2.0)
    # A constant offset changes position error only.
    assert metrics.joint_velocity_error(q_ref + 1.0, q_ref) == pytest.approx(0.0)
    assert metrics.joint_position_error(q_ref + 1.0, q_ref) == pytest.approx(np.sqrt(2) * 1e3)


def test_root_errors():
    T = 20
    p_ref = np.zeros((T, 3))
    p = p_ref + np.array([0.03, 0.04, 0.0])  # 5 cm off, constant
    assert metrics.root_position_error(p, p_ref) == pytest.approx(50.0)
    assert metrics.root_velocity_error(p, p_ref) == pytest.approx(0.0)
    drift = p_ref.copy()
    drift[:, 0] = 0.002 * np.arange(T)  # 2 mm per frame
    assert metrics.root_velocity_error(drift, p_ref) == pytest.approx(2.0)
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
    assert metrics.success_rate(rs) == pytest.approx(0.75)
