"""Motions the project makes itself (no third-party data): a keyframed G1 punch for the demo and tests.

The punch is authored in joint space on the 23-DOF G1: a guard stance, a right straight punch, a
recovery, a left punch and back to guard, with the root still and the feet planted. Keyframes are
joined by a C2-continuous quintic blend so velocities and accelerations are smooth.
"""

from __future__ import annotations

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
    T = len(t)
    root_pos = np.tile([0.0, 0.0, 0.0], (T, 1))
    root_quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    motion = RobotMotion(fps=fps, robot=variant, joint_names=robot.joint_names, joint_pos=joint_pos,
                         root_pos=root_pos, root_quat=root_quat, contact=np.ones((T, 2)), skill=skill,
                         source="rpgkit keyframed sample")
    # Put the soles on the floor: lift the root by the lowest foot-sole height at frame 0.
    motion = motion.with_bodies()
    names = motion.body_names
    feet = [names.index("left_ankle_roll_link"), names.index("right_ankle_roll_link")]
    from rpgkit.robot.model import FOOT_SPHERE_RADIUS

    sole_below_ankle = 0.03 + FOOT_SPHERE_RADIUS  # URDF foot contact points sit 3 cm below the ankle roll frame
    lift = sole_below_ankle - motion.body_pos_w[0, feet, 2].min()
    root_pos[:, 2] += lift
    return RobotMotion(fps=fps, robot=variant, joint_names=robot.joint_names, joint_pos=joint_pos,
                       root_pos=root_pos, root_quat=root_quat, contact=np.ones((T, 2)), skill=skill,
                       source="rpgkit keyframed sample").with_bodies()


def punch_sample() -> RobotMotion:
    """The demo's keyframed double punch (3 s at 30 fps)."""
    return keyframed_motion(PUNCH_KEYFRAMES, skill="punch")
