"""Reference motions for the evaluator: load a clip from any supported file and sample it in time.

``load_reference(path)`` reads an rpgkit motion ``.npz`` or an ASAP/PBHC joblib ``.pkl`` (through
``rpgkit.motionlib.import_motion`` when that importer exists, else a restricted unpickler here).
``ReferenceClip`` precomputes velocities and the 27 tracked-point positions once, then answers
``state(t)`` queries with linear interpolation (slerp for the root) the way ASAP's motion lib does:
frames ``floor(t*fps)`` and the next one, clip length ``(T-1)/fps``.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from rpgkit.errors import MotionFormatError
from rpgkit.motionlib import RobotMotion, load_motion, reorder_joints
from rpgkit.robot import Robot, load_robot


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


class _NumpyOnlyUnpickler(pickle.Unpickler):
    """Allows only the numpy/builtin types a joblib motion pickle needs (never arbitrary code)."""

    _ALLOWED = {
        ("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"),
        ("numpy._core.multiarray", "scalar"), ("joblib.numpy_pickle", "NumpyArrayWrapper"),
        ("builtins", "dict"), ("builtins", "list"), ("builtins", "tuple"), ("collections", "OrderedDict"),
    }

    def find_class(self, module: str, name: str):  # noqa: D102
        if (module, name) in self._ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to load {module}.{name}")


def _load_asap_pkl(path: Path, robot: str = "g1_23dof") -> RobotMotion:
    """ASAP/PBHC ``{key: {root_trans_offset, root_rot (xyzw), dof, fps, ...}}`` -> RobotMotion (first clip)."""
    from joblib import numpy_pickle

    # joblib's own unpickler handles its array wrappers; restrict what it may construct.
    class _Restricted(numpy_pickle.NumpyUnpickler):
        def find_class(self, module, name):
            if (module, name) in _NumpyOnlyUnpickler._ALLOWED or module.startswith("joblib"):
                return super().find_class(module, name)
            raise pickle.UnpicklingError(f"refusing to load {module}.{name}")

    try:
        with open(path, "rb") as f:
            raw = _Restricted(str(path), f, ensure_native_byte_order=True).load()
    except pickle.UnpicklingError as exc:
        raise MotionFormatError(path, None, f"not a plain motion pickle ({exc})") from None
    except Exception as exc:
        raise MotionFormatError(path, None, f"not a readable joblib .pkl ({exc.__class__.__name__}: {exc})") from None
    if not isinstance(raw, dict) or not raw:
        raise MotionFormatError(path, None, "expected a dict {clip_name: {root_trans_offset, root_rot, dof, fps}}")
    key = next(iter(raw))
    clip = raw[key]
    for field in ("root_trans_offset", "root_rot", "dof", "fps"):
        if field not in clip:
            raise MotionFormatError(path, field, f"required field missing (clip {key!r} has {sorted(clip)})")
    from rpgkit.robot import g1

    dof = np.asarray(clip["dof"], dtype=np.float64)
    names = g1.joint_names(robot)
    if dof.shape[1] != len(names):
        raise MotionFormatError(path, "dof", f"expected (T, {len(names)}) for {robot}, got {dof.shape}")
    motion = RobotMotion(
        fps=float(clip["fps"]), robot=robot, joint_names=names, joint_pos=dof,
        root_pos=np.asarray(clip["root_trans_offset"], dtype=np.float64),
        root_quat=_quat_xyzw_to_wxyz(clip["root_rot"]),
        contact=np.asarray(clip["contact_mask"], dtype=np.float64) if "contact_mask" in clip else None,
        skill=key, source=str(path),
    )
    return motion.validate(path)


def load_reference(path: str | Path) -> RobotMotion:
    """Read a robot motion: rpgkit ``.npz`` or ASAP/PBHC ``.pkl`` (root quaternion converted xyzw -> wxyz)."""
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    if path.suffix == ".npz":
        return load_motion(path)
    if path.suffix == ".pkl":
        try:
            from rpgkit.motionlib import import_motion  # the motion engineer's importer, once it exists
        except ImportError:
            return _load_asap_pkl(path)
        return import_motion(path)
    raise MotionFormatError(path, None, "unsupported motion file; expected .npz (rpgkit) or .pkl (ASAP/PBHC)")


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
        from rpgkit.robot.kinematics import forward_kinematics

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
            time=t, duration=self.duration, phase=t / self.duration, joint_pos=lerp(self.joint_pos), joint_vel=lerp(self.joint_vel),
            root_pos=lerp(self.root_pos), root_quat=quat, root_lin_vel_w=lerp(self.root_lin_vel_w),
            root_ang_vel_w=lerp(self.root_ang_vel_w), body_pos_w=lerp(self.body_pos_w),
        )
