"""Reference motions for the evaluator: load a clip from any supported file and sample it in time.

``load_reference(path)`` reads any robot motion ``rpgkit.motionlib.import_motion`` knows (rpgkit
``.npz``, ASAP/PBHC joblib ``.pkl``, mjlab ``.npz``, LAFAN ``.csv``, GMR ``.pkl``).
``ReferenceClip`` precomputes velocities and the 27 tracked-point positions once, then answers
``state(t)`` queries with linear interpolation (slerp for the root) the way ASAP's motion lib does:
frames ``floor(t*fps)`` and the next one, clip length ``(T-1)/fps``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from rpgkit.errors import MotionFormatError
from rpgkit.motionlib import RobotMotion, import_motion, reorder_joints
from rpgkit.robot import Robot, load_robot
from rpgkit.robot.kinematics import forward_kinematics


@dataclass(frozen=True)
class ReferenceState:
    """The reference at one instant. World frame, z-up; metres, radians, seconds; quaternion wxyz.

    Attributes:
        time: clip time [s] (clamped to ``[0, duration]``).
        duration: clip length [s], ``(T - 1) / fps``.
        phase: ``time / duration`` in [0, 1] (ASAP's ``ref_motion_phase``).
        joint_pos, joint_vel: (J,) [rad], [rad/s] in the robot's joint order.
        root_pos, root_quat: (3,) [m], (4,) wxyz.
        root_lin_vel_w, root_ang_vel_w: (3,) world-frame velocities [m/s], [rad/s].
        body_pos_w: (27, 3) tracked-point positions [m].
    """

    time: float
    duration: float
    phase: float
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray
    root_lin_vel_w: np.ndarray
    root_ang_vel_w: np.ndarray
    body_pos_w: np.ndarray


def _quat_xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, dtype=np.float64)[..., [3, 0, 1, 2]]


def _quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, dtype=np.float64)[..., [1, 2, 3, 0]]


def load_reference(path: str | Path) -> RobotMotion:
    """Read a robot motion file of any format ``rpgkit.motionlib.import_motion`` supports (quaternions wxyz)."""
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    return import_motion(path)


class ReferenceClip:
    """One reference motion, resampled on demand. Velocities are finite differences of the file's poses."""

    def __init__(self, motion: RobotMotion, robot: Robot | None = None, name: str | None = None) -> None:
        self.robot = robot if robot is not None else load_robot(motion.robot)
        self.motion = motion
        self.name = name or motion.skill or Path(motion.source).stem or "clip"
        self.fps = float(motion.fps)
        self.joint_pos = reorder_joints(motion.joint_pos, motion.joint_names, self.robot.joint_names)
        self.root_pos = np.asarray(motion.root_pos, dtype=np.float64)
        q = np.asarray(motion.root_quat, dtype=np.float64)
        self.root_quat = q / np.linalg.norm(q, axis=1, keepdims=True)
        dt = 1.0 / self.fps
        self.joint_vel = np.gradient(self.joint_pos, dt, axis=0)
        self.root_lin_vel_w = np.gradient(self.root_pos, dt, axis=0)
        rot = Rotation.from_quat(_quat_wxyz_to_xyzw(self.root_quat))
        # World angular velocity between frames: log(R_{t+1} R_t^T) / dt, forward/backward at the ends.
        rel = (rot[1:] * rot[:-1].inv()).as_rotvec() / dt
        self.root_ang_vel_w = np.concatenate([rel[:1], 0.5 * (rel[1:] + rel[:-1]), rel[-1:]], axis=0)
        self._slerp = Slerp(np.arange(self.num_frames) * dt, rot)
        self.body_pos_w, _ = forward_kinematics(self.robot, self.root_pos, self.root_quat, self.joint_pos)

    @property
    def num_frames(self) -> int:
        return int(self.joint_pos.shape[0])

    @property
    def duration(self) -> float:
        """Clip length [s], ``(T - 1) / fps``."""
        return (self.num_frames - 1) / self.fps

    def state(self, t: float) -> ReferenceState:
        """The reference at clip time ``t`` [s], clamped to the clip."""
        t = float(np.clip(t, 0.0, self.duration))
        x = t * self.fps
        i0 = min(int(np.floor(x)), self.num_frames - 2)
        a = x - i0

        def lerp(arr: np.ndarray) -> np.ndarray:
            return (1.0 - a) * arr[i0] + a * arr[i0 + 1]

        quat = _quat_xyzw_to_wxyz(self._slerp([t]).as_quat()[0])
        return ReferenceState(
            time=t, duration=self.duration, phase=t / self.duration, joint_pos=lerp(self.joint_pos),
            joint_vel=lerp(self.joint_vel),
            root_pos=lerp(self.root_pos), root_quat=quat, root_lin_vel_w=lerp(self.root_lin_vel_w),
            root_ang_vel_w=lerp(self.root_ang_vel_w), body_pos_w=lerp(self.body_pos_w),
        )
