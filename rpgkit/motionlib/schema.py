"""The rpgkit robot-motion file (``.npz``, schema version 1), validated on load.

Fields (DESIGN.md): ``fps``, ``robot`` ("g1_23dof" | "g1_29dof"), ``joint_names``, ``joint_pos (T,J)``,
``root_pos (T,3)``, ``root_quat (T,4)`` **wxyz**, ``body_names``, ``body_pos_w (T,B,3)``,
``body_quat_w (T,B,4)`` wxyz, optional ``contact (T,2)`` (left, right foot in [0, 1]), ``skill``,
``source``, ``schema_version``. Velocities are derived, never trusted from files.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rpgkit.atomic import write_atomic
from rpgkit.errors import MotionFormatError
from rpgkit.npz_fields import floats, number, read_npz
from rpgkit.robot import g1

SCHEMA_VERSION = 1
_REQUIRED = ("fps", "robot", "joint_names", "joint_pos", "root_pos", "root_quat")


@dataclass(frozen=True)
class RobotMotion:
    """One G1 reference motion. Arrays are float64; quaternions wxyz; metres, radians, seconds."""

    fps: float
    robot: str
    joint_names: tuple[str, ...]
    joint_pos: np.ndarray  # (T, J)
    root_pos: np.ndarray  # (T, 3)
    root_quat: np.ndarray  # (T, 4) wxyz
    body_names: tuple[str, ...] = ()
    body_pos_w: np.ndarray | None = None  # (T, B, 3)
    body_quat_w: np.ndarray | None = None  # (T, B, 4) wxyz
    contact: np.ndarray | None = None  # (T, 2) left/right foot contact in [0, 1]
    skill: str = ""
    source: str = ""
    meta: dict = field(default_factory=dict, compare=False)

    @property
    def num_frames(self) -> int:
        return int(self.joint_pos.shape[0])

    @property
    def duration(self) -> float:
        """Length in seconds, ``(T - 1) / fps`` (ASAP's convention)."""
        return (self.num_frames - 1) / self.fps

    def validate(self, path: object = "<motion>") -> RobotMotion:
        """Check shapes, names, finiteness and units; return self. Raises :class:`MotionFormatError`."""
        validate_fields(self, path)
        return self

    def cut(self, start: float, end: float | None = None) -> RobotMotion:
        """The frames from ``start`` to ``end`` seconds (both inclusive, snapped to frames; ``end`` None = last).

        Root and bodies keep their world placement (MotionLib re-anchors at use), contacts are cut alike.
        """
        T = self.num_frames
        i0 = int(round(start * self.fps))
        i1 = T - 1 if end is None else int(round(end * self.fps))
        if not (0 <= i0 < i1 <= T - 1):
            raise MotionFormatError(
                "<motion>", "cut", f"range {start:g}..{end if end is not None else self.duration:g} s must lie "
                f"inside 0..{self.duration:.3f} s and span at least two frames"
            )
        sl = slice(i0, i1 + 1)

        def part(x):
            return None if x is None else x[sl].copy()

        return replace(
            self, joint_pos=part(self.joint_pos), root_pos=part(self.root_pos), root_quat=part(self.root_quat),
            body_pos_w=part(self.body_pos_w), body_quat_w=part(self.body_quat_w), contact=part(self.contact),
            source=f"{self.source} [{i0 / self.fps:.3f}..{i1 / self.fps:.3f} s]".strip(),
        )

    def fingerprint(self) -> str:
        """A short hash of what a policy tracks: fps, joint names, joint and root trajectories.

        Values are rounded to 1e-5 (10 µm, 10 µrad) first, so the same clip prepared on another machine or
        numpy build gives the same hash; skill, source, bodies and contacts do not enter it.
        """
        import hashlib

        h = hashlib.sha256(f"{float(self.fps):.6f}|{','.join(self.joint_names)}|".encode())
        for x in (self.joint_pos, self.root_pos, self.root_quat):
            rounded = np.round(np.asarray(x, dtype=np.float64), 5) + 0.0  # + 0.0 turns -0.0 into 0.0
            h.update(np.ascontiguousarray(rounded).tobytes())
        return h.hexdigest()[:16]

    def with_bodies(self) -> RobotMotion:
        """A copy with ``body_pos_w``/``body_quat_w`` of the 27 tracked points from our own FK."""
        from rpgkit.robot import load_robot
        from rpgkit.robot.kinematics import forward_kinematics

        robot = load_robot(self.robot)
        q = reorder_joints(self.joint_pos, self.joint_names, robot.joint_names, "<motion>")
        pos, quat = forward_kinematics(robot, self.root_pos, self.root_quat, q)
        return replace(self, body_names=robot.tracked_point_names, body_pos_w=pos, body_quat_w=quat)

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically (temp file + rename) so no half-written file is left behind."""
        self.validate(path)
        path = Path(path)
        arrays = {
            "fps": np.asarray(self.fps, dtype=np.float64),
            "robot": np.asarray(self.robot),
            "joint_names": np.asarray(self.joint_names),
            "joint_pos": self.joint_pos,
            "root_pos": self.root_pos,
            "root_quat": self.root_quat,
            "body_names": np.asarray(self.body_names, dtype=str),
            "skill": np.asarray(self.skill),
            "source": np.asarray(self.source),
            "schema_version": np.asarray(SCHEMA_VERSION),
        }
        if self.body_pos_w is not None:
            arrays["body_pos_w"] = self.body_pos_w
            arrays["body_quat_w"] = self.body_quat_w
        if self.contact is not None:
            arrays["contact"] = self.contact
        return write_atomic(path, lambda f: np.savez_compressed(f, **arrays), suffix=".npz")


def _shape_error(path, name, expected, got) -> MotionFormatError:
    return MotionFormatError(path, name, f"expected shape {expected}, got {tuple(got)}")


def validate_fields(m: RobotMotion, path: object) -> None:
    if m.robot not in g1.VARIANTS:
        raise MotionFormatError(path, "robot", f"unknown robot {m.robot!r}; valid: {list(g1.VARIANTS)}")
    if not np.isfinite(m.fps) or m.fps <= 0 or m.fps > 1000:
        raise MotionFormatError(path, "fps", f"expected a frame rate in (0, 1000] Hz, got {m.fps}")
    valid = g1.joint_names(m.robot)
    unknown = [n for n in m.joint_names if n not in valid]
    if unknown:
        raise MotionFormatError(path, "joint_names",
                                f"unknown joints {unknown}; valid joints of {m.robot}: {list(valid)}")
    if sorted(m.joint_names) != sorted(valid):
        missing = [n for n in valid if n not in m.joint_names]
        raise MotionFormatError(path, "joint_names", f"missing joints {missing} for {m.robot}")
    T = m.joint_pos.shape[0] if m.joint_pos.ndim == 2 else -1
    J = len(m.joint_names)
    checks = [("joint_pos", m.joint_pos, (T, J)), ("root_pos", m.root_pos, (T, 3)), ("root_quat", m.root_quat, (T, 4))]
    if m.body_pos_w is not None or m.body_quat_w is not None:
        B = len(m.body_names)
        if m.body_pos_w is None or m.body_quat_w is None:
            raise MotionFormatError(path, "body_quat_w" if m.body_quat_w is None else "body_pos_w",
                                    "body_pos_w and body_quat_w come together")
        checks += [("body_pos_w", m.body_pos_w, (T, B, 3)), ("body_quat_w", m.body_quat_w, (T, B, 4))]
    if m.contact is not None:
        checks.append(("contact", m.contact, (T, 2)))
    if T < 2:
        raise MotionFormatError(path, "joint_pos", f"expected (T, {J}) with T >= 2 frames, got {m.joint_pos.shape}")
    for name, arr, shape in checks:
        if arr.shape != shape:
            raise _shape_error(path, name, shape, arr.shape)
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise MotionFormatError(path, name, f"contains NaN/inf (first at index {tuple(bad.tolist())})")
    norms = np.linalg.norm(m.root_quat, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        i = int(np.argmax(np.abs(norms - 1.0)))
        raise MotionFormatError(path, "root_quat",
                                f"quaternions must have unit norm; frame {i} has norm {norms[i]:.4f}")
    if np.abs(m.joint_pos).max() > 2 * np.pi:
        raise MotionFormatError(path, "joint_pos",
                                f"values up to {np.abs(m.joint_pos).max():.1f}: expected radians, not degrees")
    if np.abs(m.root_pos[:, 2]).max() > 10:
        raise MotionFormatError(path, "root_pos",
                                f"root height up to {np.abs(m.root_pos[:, 2]).max():.1f}: expected metres")


def reorder_joints(values: np.ndarray, names: tuple[str, ...] | list[str], target: tuple[str, ...],
                   path: object = "<motion>") -> np.ndarray:
    """Columns of ``values`` (…, len(names)) reordered to ``target``; names missing from ``target`` dropped."""
    missing = [n for n in target if n not in names]
    if missing:
        raise MotionFormatError(path, "joint_names", f"missing joints {missing}")
    idx = [list(names).index(n) for n in target]
    return values[..., idx]


def _str(x: np.ndarray) -> str:
    return str(x.item()) if x.shape == () else str(x)


def load_motion(path: str | os.PathLike) -> RobotMotion:
    """Read and validate a robot motion written by :meth:`RobotMotion.save`."""
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    z = read_npz(path)  # object/complex arrays are refused here, by field
    with z:
        missing = [k for k in _REQUIRED if k not in z.files]
        if missing:
            raise MotionFormatError(path, missing[0], f"required field missing (file has {sorted(z.files)})")
        version = number(path, z, "schema_version", int) if "schema_version" in z.files else SCHEMA_VERSION
        if version > SCHEMA_VERSION:
            raise MotionFormatError(path, "schema_version",
                                    f"version {version} is newer than this rpgkit ({SCHEMA_VERSION})")
        get = lambda k: floats(path, z, k)  # noqa: E731
        motion = RobotMotion(
            fps=number(path, z, "fps"),
            robot=_str(z["robot"]),
            joint_names=tuple(str(n) for n in z["joint_names"]),
            joint_pos=get("joint_pos"),
            root_pos=get("root_pos"),
            root_quat=get("root_quat"),
            body_names=tuple(str(n) for n in z["body_names"]) if "body_names" in z.files else (),
            body_pos_w=get("body_pos_w"),
            body_quat_w=get("body_quat_w"),
            contact=get("contact"),
            skill=_str(z["skill"]) if "skill" in z.files else "",
            source=_str(z["source"]) if "source" in z.files else "",
        )
    return motion.validate(path)
