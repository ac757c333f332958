"""Forward kinematics of the G1 over whole trajectories (MuJoCo ``mj_kinematics``, run once per frame)."""

from __future__ import annotations

import mujoco
import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.robot.model import Robot


def forward_kinematics(
    robot: Robot, root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Poses of the 27 tracked points for every frame.

    Args:
        robot: the robot (its ``tracked_point_names`` fix the output order).
        root_pos: (T, 3) pelvis position in the world [m].
        root_quat: (T, 4) pelvis orientation, **wxyz**.
        joint_pos: (T, J) joint angles in the robot's policy order [rad].

    Returns:
        ``(pos, quat)``: (T, 27, 3) world positions [m] and (T, 27, 4) wxyz orientations; an extended
        point (hand, head) carries its parent body's orientation.
    """
    T = joint_pos.shape[0]
    if joint_pos.shape != (T, robot.num_joints) or root_pos.shape != (T, 3) or root_quat.shape != (T, 4):
        raise RpgkitError(
            f"forward_kinematics: expected root_pos (T,3), root_quat (T,4), joint_pos (T,{robot.num_joints}); "
            f"got {root_pos.shape}, {root_quat.shape}, {joint_pos.shape}"
        )
    m = robot.mj_model
    d = mujoco.MjData(m)
    idx = robot.mj_indices()
    site_body = m.site_bodyid[idx.track_site]
    pos = np.empty((T, len(idx.track_site), 3))
    quat = np.empty((T, len(idx.track_site), 4))
    quat_norm = root_quat / np.linalg.norm(root_quat, axis=1, keepdims=True)
    for t in range(T):
        d.qpos[:3] = root_pos[t]
        d.qpos[3:7] = quat_norm[t]
        d.qpos[idx.qpos] = joint_pos[t]
        mujoco.mj_kinematics(m, d)
        pos[t] = d.site_xpos[idx.track_site]
        quat[t] = d.xquat[site_body]
    return pos, quat
