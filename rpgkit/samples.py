"""Motions the project makes itself (no third-party data): a keyframed G1 punch for the demo and tests.

The punch is authored in joint space on the 23-DOF G1: a guard stance, a right straight punch, a
recovery, a left punch and back to guard, with the root still and the feet planted. Keyframes are
joined by a C2-continuous quintic blend so velocities and accelerations are smooth.
"""

from __future__ import annotations

import mujoco
import numpy as np

from rpgkit.motionlib import RobotMotion
from rpgkit.robot import load_robot

# (time [s], {joint: angle [rad]}) on top of the ASAP default pose. On the G1 the forearm is at right
# angles to the upper arm at elbow = 0 and the arm is straight near elbow = +pi/2 (found by FK).
_GUARD = {
    "left_shoulder_pitch_joint": -0.7, "left_shoulder_roll_joint": 0.2, "left_elbow_joint": -0.6,
    "right_shoulder_pitch_joint": -0.7, "right_shoulder_roll_joint": -0.2, "right_elbow_joint": -0.6,
    "waist_yaw_joint": 0.0,
}
_RIGHT_PUNCH = {
    **_GUARD, "right_shoulder_pitch_joint": -1.55, "right_shoulder_roll_joint": 0.1, "right_elbow_joint": 1.5,
    "waist_yaw_joint": 0.35,
}
_LEFT_PUNCH = {
    **_GUARD, "left_shoulder_pitch_joint": -1.55, "left_shoulder_roll_joint": -0.1, "left_elbow_joint": 1.5,
    "waist_yaw_joint": -0.35,
}
PUNCH_KEYFRAMES: tuple[tuple[float, dict[str, float]], ...] = (
    (0.0, {}),
    (0.6, _GUARD),
    (0.9, _GUARD),
    (1.15, _RIGHT_PUNCH),
    (1.5, _GUARD),
    (1.9, _GUARD),
    (2.15, _LEFT_PUNCH),
    (2.5, _GUARD),
    (3.0, {}),
)


def _quintic(s: np.ndarray) -> np.ndarray:
    return s**3 * (10 - 15 * s + 6 * s**2)


def keyframed_motion(keyframes, fps: float = 30.0, skill: str = "punch", variant: str = "g1_23dof") -> RobotMotion:
    """Blend joint-space keyframes (time, {joint: offset from default}) into a RobotMotion with FK bodies."""
    robot = load_robot(variant)
    times = np.array([k[0] for k in keyframes])
    poses = np.tile(robot.default_joint_pos, (len(keyframes), 1))
    for i, (_, joints) in enumerate(keyframes):
        for name, value in joints.items():
            poses[i, robot.joint_index(name)] = value
    t = np.arange(int(round(times[-1] * fps)) + 1) / fps
    seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    s = _quintic((t - times[seg]) / (times[seg + 1] - times[seg]))
    joint_pos = poses[seg] + s[:, None] * (poses[seg + 1] - poses[seg])
    joint_pos = np.clip(joint_pos, robot.joint_lower, robot.joint_upper)
    root_pos, root_quat, joint_pos = _balance_on_planted_feet(robot, joint_pos)
    T = len(t)
    return RobotMotion(fps=fps, robot=variant, joint_names=robot.joint_names, joint_pos=joint_pos,
                       root_pos=root_pos, root_quat=root_quat, contact=np.ones((T, 2)), skill=skill,
                       source="rpgkit keyframed sample").with_bodies()


def _balance_on_planted_feet(robot, joint_pos: np.ndarray, iters: int = 4):
    """Keep the whole-body CoM over the feet while the arms move, with both feet planted.

    Moving the arms forward shifts the CoM by several cm, which tips a PD-held robot onto its toes.
    Per frame, both ankle pitches get the offset that puts the CoM back at its frame-0 x (solved by
    secant steps), and the root pose is recomputed from the planted left foot so neither foot moves.
    Returns (root_pos (T,3), root_quat (T,4) wxyz, joint_pos (T,J)).
    """
    from scipy.spatial.transform import Rotation

    from rpgkit.robot.model import FOOT_SPHERE_RADIUS

    m = robot.mj_model
    d = mujoco.MjData(m)
    idx = robot.mj_indices()
    foot = idx.foot_body[0]
    ankles = [robot.joint_index("left_ankle_pitch_joint"), robot.joint_index("right_ankle_pitch_joint")]

    def root_and_com(q):
        # FK with the root at the origin gives the foot pose and CoM in the root frame.
        d.qpos[:] = 0
        d.qpos[3] = 1.0
        d.qpos[idx.qpos] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        r_foot = Rotation.from_quat(d.xquat[foot], scalar_first=True)
        r_root = r_foot_w * r_foot.inv()
        p_root = p_foot_w - r_root.apply(d.xpos[foot])
        return p_root, r_root, p_root + r_root.apply(d.subtree_com[1])

    # World pose of the planted foot: flat, sole on z = 0, as in the default pose.
    d.qpos[:] = 0
    d.qpos[3] = 1.0
    d.qpos[idx.qpos] = joint_pos[0]
    mujoco.mj_kinematics(m, d)
    r_foot_w = Rotation.from_quat(d.xquat[foot], scalar_first=True)
    p_foot_w = d.xpos[foot] - d.xpos[1]
    p_foot_w[2] = 0.03 + FOOT_SPHERE_RADIUS  # contact points sit 3 cm below the ankle-roll frame
    target_x = root_and_com(joint_pos[0])[2][0]

    T = len(joint_pos)
    out_q = joint_pos.copy()
    root_pos = np.empty((T, 3))
    root_quat = np.empty((T, 4))
    for t in range(T):
        q = joint_pos[t].copy()
        deltas, errors = [0.0, 0.05], []
        for k in range(iters + 2):
            q[ankles] = joint_pos[t, ankles] + deltas[k]
            errors.append(root_and_com(q)[2][0] - target_x)
            if k >= 1:
                slope = (errors[k] - errors[k - 1]) / (deltas[k] - deltas[k - 1] + 1e-12)
                if abs(errors[k]) < 1e-5 or abs(slope) < 1e-9:
                    break
                deltas.append(deltas[k] - errors[k] / slope)
        q[ankles] = np.clip(q[ankles], robot.joint_lower[ankles], robot.joint_upper[ankles])
        p_root, r_root, _ = root_and_com(q)
        out_q[t] = q
        root_pos[t] = p_root
        root_quat[t] = r_root.as_quat(scalar_first=True)
    return root_pos, root_quat, out_q


def punch_sample() -> RobotMotion:
    """The demo's keyframed double punch (3 s at 30 fps)."""
    return keyframed_motion(PUNCH_KEYFRAMES, skill="punch")
