"""The human clip ``.npz`` (DESIGN.md): AMASS-compatible keys plus world joint positions.

Keys: ``poses (T,72|156|165)`` axis-angle, ``trans (T,3)``, ``betas``, ``gender``, ``mocap_framerate``
(AMASS), plus rpgkit's ``joint_names``, ``joints (T,J,3)`` world metres z-up, ``confidence (T,J)``
(where known), ``source``, ``schema_version``. Sources without SMPL rotations (BVH) store
``joints`` only. A plain AMASS file (no rpgkit keys) loads too: joints come from SMPL FK.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rpgkit.atomic import write_atomic
from rpgkit.errors import MotionFormatError
from rpgkit.npz_fields import floats, number, read_npz

SCHEMA_VERSION = 1


def check_root_scale(path: object, joints: np.ndarray, fps: float, field: str = "trans") -> None:
    """Refuse a root track that is implausible for the body's own size (translations in cm or mm).

    A body of stature s (the per-frame vertical extent of its joints) does not stand 5 s above the
    ground plane z=0 nor move faster than 8 s per second (13.6 m/s for 1.7 m: a sprinter's pace).
    """
    stature = max(float(np.median(np.ptp(joints[..., 2], axis=1))), 0.3)
    height = float(np.median(np.abs(joints[:, 0, 2])))
    if height > 5 * stature:
        raise MotionFormatError(path, field, f"the pelvis is {height:.1f} units above the ground for a body "
                                f"{stature:.2f} tall: expected metres (are the translations in cm or mm?)")
    speed = float(np.median(np.linalg.norm(np.diff(joints[:, 0, :2], axis=0), axis=1))) * fps
    if speed > 8 * stature:
        raise MotionFormatError(path, field, f"the root moves at {speed:.1f} units/s (median) for a body "
                                f"{stature:.2f} tall: expected metres (are the translations in cm or mm?)")


@dataclass(frozen=True)
class HumanClip:
    """One human motion. World frame z-up, metres, radians, seconds.

    Attributes:
        fps: frame rate [Hz].
        joint_names: names of the ``J`` joints (SMPL names where the joint is an SMPL joint).
        joints: (T, J, 3) world joint positions [m], z-up.
        poses: (T, 72|156|165) SMPL axis-angle, or None (e.g. BVH input).
        trans: (T, 3) SMPL root translation [m], or None.
        betas: SMPL shape coefficients (may be empty).
        gender: ``neutral``, ``male`` or ``female``.
        confidence: (T, J) in [0, 1] where known (video), else None.
        source: where it came from (file name, reader).
    """

    fps: float
    joint_names: tuple[str, ...]
    joints: np.ndarray
    poses: np.ndarray | None = None
    trans: np.ndarray | None = None
    betas: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gender: str = "neutral"
    confidence: np.ndarray | None = None
    source: str = ""

    @property
    def num_frames(self) -> int:
        return int(self.joints.shape[0])

    def joint(self, name: str) -> np.ndarray:
        """(T, 3) positions of one joint; unknown names raise an error listing the valid ones."""
        from rpgkit.errors import UnknownNameError

        if name not in self.joint_names:
            raise UnknownNameError("joint", name, self.joint_names)
        return self.joints[:, self.joint_names.index(name)]

    def validate(self, path: object = "<human clip>") -> HumanClip:
        if not np.isfinite(self.fps) or not 0 < self.fps <= 1000:
            raise MotionFormatError(path, "mocap_framerate", f"expected a frame rate in (0, 1000] Hz, got {self.fps}")
        j = self.joints
        if j.ndim != 3 or j.shape[1:] != (len(self.joint_names), 3) or j.shape[0] < 2:
            raise MotionFormatError(path, "joints", f"expected (T>=2, {len(self.joint_names)}, 3), got {j.shape}")
        T = j.shape[0]
        checks = [("joints", j)]
        if self.poses is not None:
            if self.poses.ndim != 2 or self.poses.shape[0] != T or self.poses.shape[1] not in (72, 156, 165):
                raise MotionFormatError(path, "poses", f"expected ({T}, 72|156|165), got {self.poses.shape}")
            checks.append(("poses", self.poses))
        if self.trans is not None:
            if self.trans.shape != (T, 3):
                raise MotionFormatError(path, "trans", f"expected ({T}, 3), got {self.trans.shape}")
            checks.append(("trans", self.trans))
        if self.confidence is not None and self.confidence.shape != (T, len(self.joint_names)):
            raise MotionFormatError(path, "confidence", f"expected ({T}, {len(self.joint_names)}), "
                                    f"got {self.confidence.shape}")
        for name, arr in checks:
            if not np.all(np.isfinite(arr)):
                bad = tuple(np.argwhere(~np.isfinite(arr))[0].tolist())
                raise MotionFormatError(path, name, f"contains NaN/inf (first at index {bad})")
        extent = float(np.ptp(j[..., 2]))
        if extent > 20:
            raise MotionFormatError(path, "joints", f"vertical extent {extent:.0f}: expected metres, not cm/mm")
        check_root_scale(path, j, self.fps, "trans" if self.trans is not None else "joints")
        return self

    def slice(self, start: int, stop: int | None = None) -> HumanClip:
        s = np.s_[start:stop]
        opt = lambda a: None if a is None else a[s]  # noqa: E731
        return replace(self, joints=self.joints[s], poses=opt(self.poses), trans=opt(self.trans),
                       confidence=opt(self.confidence))

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically (temp file + rename)."""
        self.validate(path)
        path = Path(path)
        arrays = {
            "mocap_framerate": np.asarray(self.fps, dtype=np.float64),
            "joint_names": np.asarray(self.joint_names, dtype=str),
            "joints": self.joints.astype(np.float64),
            "betas": np.asarray(self.betas, dtype=np.float64),
            "gender": np.asarray(self.gender),
            "source": np.asarray(self.source),
            "schema_version": np.asarray(SCHEMA_VERSION),
        }
        for key in ("poses", "trans", "confidence"):
            if getattr(self, key) is not None:
                arrays[key] = np.asarray(getattr(self, key), dtype=np.float64)
        return write_atomic(path, lambda f: np.savez_compressed(f, **arrays), suffix=".npz")


def _str(x: np.ndarray) -> str:
    x = np.asarray(x)
    if x.dtype.kind == "S":
        return x.tobytes().decode(errors="replace").strip("\x00")
    return str(x.item()) if x.shape == () else str(x.reshape(-1)[0])


def load_human_clip(path: str | os.PathLike, offsets: np.ndarray | None = None,
                    height: float | None = None) -> HumanClip:
    """Read an rpgkit human clip, or a plain AMASS npz (joints then come from SMPL FK).

    ``offsets``/``height`` choose the skeleton for plain AMASS files (see :mod:`rpgkit.human.amass`).
    """
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    z = read_npz(path)  # object/complex arrays are refused here, by field
    with z:
        files = set(z.files)
        if "joints" not in files or "joint_names" not in files:
            from rpgkit.human.amass import read_amass

            return read_amass(path, offsets=offsets, height=height)
        version = number(path, z, "schema_version", int) if "schema_version" in files else SCHEMA_VERSION
        if version > SCHEMA_VERSION:
            raise MotionFormatError(path, "schema_version",
                                    f"version {version} is newer than this rpgkit ({SCHEMA_VERSION})")
        fps_key = next((k for k in ("mocap_framerate", "mocap_frame_rate", "fps") if k in files), None)
        if fps_key is None:
            raise MotionFormatError(path, "mocap_framerate", f"frame rate missing (file has {sorted(files)})")
        get = lambda k: floats(path, z, k)  # noqa: E731
        clip = HumanClip(
            fps=number(path, z, fps_key),
            joint_names=tuple(str(n) for n in z["joint_names"]),
            joints=get("joints"),
            poses=get("poses"),
            trans=get("trans"),
            betas=get("betas") if "betas" in files else np.zeros(0),
            gender=_str(z["gender"]) if "gender" in files else "neutral",
            confidence=get("confidence"),
            source=_str(z["source"]) if "source" in files else path.name,
        )
    return clip.validate(path)
