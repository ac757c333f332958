"""Numbers a person checks before training on a motion: ranges, limit violations, speeds, contact."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpgkit.motionlib.derive import foot_contact, linear_velocity
from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.robot import g1


@dataclass(frozen=True)
class JointStats:
    """One joint over a clip [rad, rad/s]; ``violation_frames`` counts frames outside the limits."""

    name: str
    min: float
    max: float
    lower: float
    upper: float
    violation_frames: int
    max_excess: float  # how far beyond the nearest limit at worst [rad] (0 if never)
    peak_speed: float
    velocity_limit: float


@dataclass(frozen=True)
class MotionStats:
    fps: float
    duration: float  # s
    num_frames: int
    robot: str
    skill: str
    source: str
    joints: tuple[JointStats, ...]
    root_height: tuple[float, float]  # min, max [m]
    root_travel: float  # horizontal distance start -> end [m]
    contact_share: tuple[float, float]  # fraction of frames each foot (left, right) is in contact (> 0.5)
    contact_source: str  # "file" or "derived (foot height/speed)"
    contact_unknown_frames: int  # frames marked 0.5 (unknown; PBHC pads its clips with them)

    @property
    def violations(self) -> tuple[JointStats, ...]:
        return tuple(j for j in self.joints if j.violation_frames)


def motion_stats(motion: RobotMotion) -> MotionStats:
    """Statistics of ``motion`` against its robot's joint position and velocity limits."""
    from rpgkit.robot import load_robot

    robot = load_robot(motion.robot)
    q = reorder_joints(motion.joint_pos, motion.joint_names, robot.joint_names)
    qd = np.abs(linear_velocity(q, motion.fps))
    lo, hi = robot.joint_lower, robot.joint_upper
    excess = np.maximum(lo - q, 0.0) + np.maximum(q - hi, 0.0)
    joints = tuple(
        JointStats(n, float(q[:, i].min()), float(q[:, i].max()), float(lo[i]), float(hi[i]),
                   int((excess[:, i] > 1e-9).sum()), float(excess[:, i].max()), float(qd[:, i].max()),
                   float(robot.velocity_limit[i]))
        for i, n in enumerate(robot.joint_names))
    if motion.contact is not None:
        contact, how = motion.contact, "file"
    else:
        m = motion if motion.body_pos_w is not None else motion.with_bodies()
        feet = [m.body_names.index(n) for n in g1.FEET_BODY_NAMES]
        contact, how = foot_contact(m.body_pos_w[:, feet], m.fps), "derived (foot height/speed)"
    share = tuple(float(x) for x in (contact > 0.5).mean(axis=0))
    unknown = int(np.any(np.abs(contact - 0.5) < 1e-9, axis=1).sum())
    return MotionStats(
        fps=motion.fps, duration=motion.duration, num_frames=motion.num_frames, robot=motion.robot,
        skill=motion.skill, source=motion.source, joints=joints,
        root_height=(float(motion.root_pos[:, 2].min()), float(motion.root_pos[:, 2].max())),
        root_travel=float(np.linalg.norm(motion.root_pos[-1, :2] - motion.root_pos[0, :2])),
        contact_share=share, contact_source=how, contact_unknown_frames=unknown,
    )
