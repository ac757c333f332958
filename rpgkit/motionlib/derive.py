"""Quantities derived from a motion's poses: velocities by finite differences and foot contact.

Files are not trusted for velocities; these are recomputed from positions and orientations at load.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def linear_velocity(x: np.ndarray, fps: float) -> np.ndarray:
    """d/dt of ``x`` (T, ...) sampled at ``fps``: central differences inside, one-sided at the ends."""
    if x.shape[0] < 2:
        return np.zeros_like(x)
    return np.gradient(x, 1.0 / fps, axis=0)


def angular_velocity(quat_wxyz: np.ndarray, fps: float) -> np.ndarray:
    """World-frame angular velocity [rad/s] of orientations ``quat_wxyz`` (T, ..., 4).

    Central: ``log(R[t+1] R[t-1]^T) / (2 dt)``; one-sided at the ends. Same shape as the input with
    the last axis 3.
    """
    T = quat_wxyz.shape[0]
    if T < 2:
        return np.zeros((*quat_wxyz.shape[:-1], 3))
    flat = quat_wxyz.reshape(T, -1, 4)[..., [1, 2, 3, 0]]  # scipy wants xyzw
    n = flat.shape[1]
    # Neighbour pairs (a, b) and their time spans: central inside, one-sided at both ends.
    a = np.r_[0, np.arange(0, T - 2), T - 2]
    b = np.r_[1, np.arange(2, T), T - 1]
    span = np.r_[1, np.full(T - 2, 2), 1] / fps
    ra = Rotation.from_quat(flat[a].reshape(-1, 4))
    rb = Rotation.from_quat(flat[b].reshape(-1, 4))
    out = (rb * ra.inv()).as_rotvec().reshape(T, n, 3) / span[:, None, None]
    return out.reshape(*quat_wxyz.shape[:-1], 3)


def foot_contact(foot_pos: np.ndarray, fps: float, height: float = 0.05, speed: float = 0.6) -> np.ndarray:
    """(T, 2) contact in {0, 1} of two feet from their (T, 2, 3) positions.

    A foot is in contact when it is within ``height`` [m] of the lowest foot height in the clip (the
    ground) and moves slower than ``speed`` [m/s] horizontally.
    """
    ground = foot_pos[..., 2].min()
    v = linear_velocity(foot_pos, fps)
    low = foot_pos[..., 2] - ground < height
    slow = np.linalg.norm(v[..., :2], axis=-1) < speed
    return (low & slow).astype(np.float64)
