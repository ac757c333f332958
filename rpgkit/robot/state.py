"""The measured state of one robot, simulated or real: the record every single-robot loop passes on.

The training env keeps its own batched torch record (``rpgkit.tracking.RobotState``); outside training
one robot at a time is measured (``rpgkit.sim.PdWorld``, the Unitree bridge) and this record carries
what was measured to the control pipeline and on into a policy's ``PolicyInput``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY_DIRECTION = np.array([0.0, 0.0, -1.0])


def quat_rotate_inverse_wxyz(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q)^T v`` for one unit quaternion ``q`` (wxyz): a world vector in the body frame."""
    w, x, y, z = q
    u = np.array([x, y, z])
    return v * (2.0 * w * w - 1.0) - 2.0 * w * np.cross(u, v) + 2.0 * u * np.dot(u, v)


def projected_gravity_wxyz(quat: np.ndarray) -> np.ndarray:
    """Gravity direction (0, 0, -1) in the body frame of orientation ``quat`` (wxyz; normalised here)."""
    q = np.asarray(quat, dtype=np.float64)
    return quat_rotate_inverse_wxyz(q / np.linalg.norm(q), GRAVITY_DIRECTION)


@dataclass(frozen=True)
class RobotMeasurement:
    """One robot's state at one instant (policy joint order; rad, rad/s, m, m/s; quaternion wxyz).

    On the real robot ``root_pos`` and ``root_lin_vel_b`` are unknown (zeros) and ``root_lin_vel_w`` is
    None; ``stamp`` is when the state was received, on the reader's clock [s].
    """

    joint_pos: np.ndarray
    joint_vel: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray
    root_lin_vel_b: np.ndarray
    root_ang_vel_b: np.ndarray
    projected_gravity: np.ndarray
    root_lin_vel_w: np.ndarray | None = None
    stamp: float = 0.0
