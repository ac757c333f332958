"""``MotionLib``: many reference motions, queried in batches on the training path (torch).

At load every motion is converted to the library's G1 variant, its 27 tracked points are computed
once by our FK (``RobotMotion.with_bodies``) and its velocities once by finite differences; all
frames of all motions are then packed into one float table on ``device``. A query turns
``(motion_id, time)`` into a frame pair by arithmetic, gathers both rows of the pair (``index_select``), lerps
the vector part and slerps the quaternions (whose angle and sign per frame pair are precomputed), so
the query path has no Python loop over environments and no FK.

Time convention (ASAP): a motion of ``T`` frames at ``fps`` lasts ``(T - 1) / fps`` s and time ``t``
sits at fractional frame ``t * fps``, i.e. ``phase * (T - 1)``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import torch

from rpgkit.errors import MotionFormatError, RpgkitError, UnknownNameError
from rpgkit.motionlib.derive import angular_velocity, foot_contact, linear_velocity
from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.robot import g1

END_MODES = ("clamp", "loop")
MOTION_SUFFIXES = (".npz", ".pkl", ".csv")


@dataclass(frozen=True)
class MotionState:
    """Reference state of a batch of queries (world frame; metres, radians, seconds; quats wxyz).

    Shapes are given for :meth:`MotionLib.query`; :meth:`MotionLib.query_future` adds a ``K`` axis
    after ``N``. Tensors may be views into one packed buffer: use ``reshape``, not ``view``.
    """

    root_pos: torch.Tensor  # (N, 3)
    root_quat: torch.Tensor  # (N, 4) wxyz
    root_lin_vel: torch.Tensor  # (N, 3) world frame
    root_ang_vel: torch.Tensor  # (N, 3) world frame
    joint_pos: torch.Tensor  # (N, J)
    joint_vel: torch.Tensor  # (N, J)
    body_pos: torch.Tensor  # (N, 27, 3) tracked points
    body_quat: torch.Tensor  # (N, 27, 4) wxyz
    body_lin_vel: torch.Tensor  # (N, 27, 3)
    body_ang_vel: torch.Tensor  # (N, 27, 3)
    contact: torch.Tensor  # (N, 2) left/right foot in [0, 1]
    phase: torch.Tensor  # (N,) in [0, 1]

    def __getitem__(self, index) -> MotionState:
        """The same state for a subset of the batch (index along N)."""
        return MotionState(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


class _Layout:
    """Column ranges of the packed per-frame table.

    ``lin`` columns are linearly interpolated; ``quat`` columns (Q quaternions) are slerped using the
    per-frame-pair angle ``theta`` and sign ``sign`` stored in the row of the pair's first frame.
    """

    def __init__(self, num_joints: int, num_points: int) -> None:
        J, P = num_joints, num_points
        sizes = [("root_pos", 3), ("root_lin_vel", 3), ("root_ang_vel", 3), ("joint_pos", J), ("joint_vel", J),
                 ("body_pos", 3 * P), ("body_lin_vel", 3 * P), ("body_ang_vel", 3 * P), ("contact", 2)]
        self.cols: dict[str, slice] = {}
        c = 0
        for name, n in sizes:
            self.cols[name] = slice(c, c + n)
            c += n
        self.lin = slice(0, c)
        self.num_quats = 1 + P  # root + tracked points
        self.quat = slice(c, c + 4 * self.num_quats)
        c += 4 * self.num_quats
        self.theta = slice(c, c + self.num_quats)
        c += self.num_quats
        self.inv_sin = slice(c, c + self.num_quats)
        c += self.num_quats
        self.sign = slice(c, c + self.num_quats)
        c += self.num_quats
        self.width = c
        self.num_joints, self.num_points = J, P


def _pair_slerp_terms(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame pair (t, t+1) of (T, Q, 4) unit quats: angle, 1/sin(angle), sign aligning q[t+1] to q[t].

    The last frame has no successor and gets angle 0 (its values are never used).
    """
    dot = np.sum(q[:-1] * q[1:], axis=-1)
    sign = np.where(dot < 0, -1.0, 1.0)
    theta = np.arccos(np.clip(np.abs(dot), 0.0, 1.0))
    theta = np.concatenate([theta, np.zeros_like(theta[:1])])
    sign = np.concatenate([sign, np.ones_like(sign[:1])])
    # For theta -> 0 slerp tends to lerp: sin((1-a)θ)/sin θ -> 1-a. A floor keeps the ratio defined.
    theta = np.maximum(theta, 1e-6)
    return theta, 1.0 / np.sin(theta), sign


class MotionLib:
    """Reference motions for batched queries. Build with :meth:`load`.

    Attributes:
        motions: the loaded :class:`RobotMotion` (on ``robot``, with body poses), in id order.
        names / skills: per motion; ``skill_names`` unique in order of first appearance.
        lengths (M,) [s], num_frames (M,), fps (M,): tensors on ``device``.
    """

    def __init__(self, motions: Sequence[RobotMotion], robot: str = "g1_23dof", device: str | torch.device = "cpu",
                 dtype: torch.dtype = torch.float32, names: Sequence[str] | None = None) -> None:
        if not motions:
            raise RpgkitError("MotionLib: no motions given")
        g1.check_variant(robot)
        from rpgkit.motionlib.io._common import convert_variant

        self.robot = robot
        self.device = torch.device(device)
        self.dtype = dtype
        self.joint_names: tuple[str, ...] = g1.joint_names(robot)
        self.body_names: tuple[str, ...] = g1.TRACKED_POINT_NAMES
        prepared = []
        for m in motions:
            m = convert_variant(m, robot)
            m = replace(m, joint_pos=reorder_joints(m.joint_pos, m.joint_names, self.joint_names),
                        joint_names=self.joint_names)
            if m.body_pos_w is None or tuple(m.body_names) != self.body_names:
                m = m.with_bodies()
            prepared.append(m)
        self.motions: list[RobotMotion] = prepared
        self.names: list[str] = list(names) if names is not None else [
            m.meta.get("name") or m.skill or f"motion_{i}" for i, m in enumerate(prepared)]
        self.skills: list[str] = [m.skill or n for m, n in zip(prepared, self.names, strict=True)]
        self.skill_names: list[str] = list(dict.fromkeys(self.skills))
        self._layout = _Layout(len(self.joint_names), len(self.body_names))
        self._build_tables()

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(cls, source: str | os.PathLike | RobotMotion | Sequence[str | os.PathLike | RobotMotion],
             robot: str = "g1_23dof", device: str | torch.device = "cpu", dtype: torch.dtype = torch.float32
             ) -> MotionLib:
        """Motions from a file, a folder (every .npz/.pkl/.csv inside, sorted), a YAML manifest
        (``motions: [{file: ..., skill: ...}]``, paths relative to the manifest) or a list of paths
        and/or :class:`RobotMotion`."""
        return cls(_collect(source, robot), robot=robot, device=device, dtype=dtype)

    def _build_tables(self) -> None:
        rows, starts = [], []
        start = 0
        for m in self.motions:
            starts.append(start)
            start += m.num_frames
            rows.append(self._pack(m))
        table = np.concatenate(rows).astype(np.float64)
        # One padding row so the (frame, frame + 1) pair of the very last frame stays in bounds.
        table = np.concatenate([table, table[-1:]])
        self._table = torch.as_tensor(table, dtype=self.dtype, device=self.device).contiguous()
        to = dict(device=self.device)
        self.num_frames = torch.tensor([m.num_frames for m in self.motions], dtype=torch.long, **to)
        self.fps = torch.tensor([m.fps for m in self.motions], dtype=self.dtype, **to)
        self.lengths = torch.tensor([m.duration for m in self.motions], dtype=self.dtype, **to)
        self._start = torch.tensor(starts, dtype=torch.long, **to)
        self._last_pair = (self.num_frames - 2).clamp(min=0)
        self._skill_index = torch.tensor([self.skill_names.index(s) for s in self.skills], dtype=torch.long, **to)

    def _pack(self, m: RobotMotion) -> np.ndarray:
        """One motion's frames as rows of the packed table (velocities derived here)."""
        L = self._layout
        T, P = m.num_frames, L.num_points
        root_quat = m.root_quat / np.linalg.norm(m.root_quat, axis=1, keepdims=True)
        body_quat = m.body_quat_w / np.linalg.norm(m.body_quat_w, axis=-1, keepdims=True)
        if m.contact is not None:
            contact = m.contact
        else:
            feet = [self.body_names.index(n) for n in g1.FEET_BODY_NAMES]
            contact = foot_contact(m.body_pos_w[:, feet], m.fps)
        quats = np.concatenate([root_quat[:, None], body_quat], axis=1)  # (T, 1+P, 4)
        theta, inv_sin, sign = _pair_slerp_terms(quats)
        row = np.empty((T, L.width))
        c = L.cols
        row[:, c["root_pos"]] = m.root_pos
        row[:, c["root_lin_vel"]] = linear_velocity(m.root_pos, m.fps)
        row[:, c["root_ang_vel"]] = angular_velocity(root_quat, m.fps)
        row[:, c["joint_pos"]] = m.joint_pos
        row[:, c["joint_vel"]] = linear_velocity(m.joint_pos, m.fps)
        row[:, c["body_pos"]] = m.body_pos_w.reshape(T, 3 * P)
        row[:, c["body_lin_vel"]] = linear_velocity(m.body_pos_w, m.fps).reshape(T, 3 * P)
        row[:, c["body_ang_vel"]] = angular_velocity(body_quat, m.fps).reshape(T, 3 * P)
        row[:, c["contact"]] = contact
        row[:, L.quat] = quats.reshape(T, -1)
        row[:, L.theta] = theta
        row[:, L.inv_sin] = inv_sin
        row[:, L.sign] = sign
        return row

    # ------------------------------------------------------------------ metadata
    @property
    def num_motions(self) -> int:
        return len(self.motions)

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def motion_ids_of_skill(self, skill: str) -> torch.Tensor:
        """LongTensor of the ids of every motion labelled ``skill``."""
        if skill not in self.skill_names:
            raise UnknownNameError("skill", skill, self.skill_names)
        return torch.nonzero(self._skill_index == self.skill_names.index(skill)).flatten()

    def skill_index(self, motion_ids: torch.Tensor) -> torch.Tensor:
        """(N,) index into ``skill_names`` of each motion id."""
        return self._skill_index[motion_ids]

    # ------------------------------------------------------------------ queries
    def _wrap_times(self, motion_ids: torch.Tensor, times: torch.Tensor, end: str) -> torch.Tensor:
        length = self.lengths[motion_ids]
        if end == "clamp":
            return torch.minimum(times.clamp(min=0.0), length)
        if end == "loop":
            return torch.remainder(times, length.clamp(min=1e-9))
        raise UnknownNameError("end mode", end, END_MODES)

    def phase(self, motion_ids: torch.Tensor, times: torch.Tensor, end: str = "clamp") -> torch.Tensor:
        """(N,) progress through each motion in [0, 1] (``end`` as in :meth:`query`)."""
        t = self._wrap_times(motion_ids, times.to(self.dtype), end)
        return t / self.lengths[motion_ids].clamp(min=1e-9)

    def query(self, motion_ids: torch.Tensor, times: torch.Tensor, end: str = "clamp") -> MotionState:
        """Interpolated reference state of motion ``motion_ids[i]`` at ``times[i]`` seconds.

        Args:
            motion_ids: (N,) long on ``device``.
            times: (N,) float seconds; outside ``[0, length]`` they are clamped or wrapped (``end``).
            end: ``"clamp"`` (hold the last frame) or ``"loop"`` (wrap around).
        """
        shape = times.shape
        ids = motion_ids.expand(shape).reshape(-1) if motion_ids.shape != shape else motion_ids.reshape(-1)
        return self._query_flat(ids, times.reshape(-1), end, shape)

    def query_future(self, motion_ids: torch.Tensor, times: torch.Tensor, steps: Sequence[int] = (1, 2),
                     dt: float = 0.02, end: str = "clamp") -> MotionState:
        """States at ``times + k * dt`` for each ``k`` in ``steps``: every field gets a K axis after N."""
        offsets = torch.as_tensor(steps, dtype=self.dtype, device=self.device) * dt
        t = times.to(self.dtype)[:, None] + offsets[None, :]
        ids = motion_ids[:, None].expand(t.shape)
        return self._query_flat(ids.reshape(-1), t.reshape(-1), end, t.shape)

    def _query_flat(self, ids: torch.Tensor, times: torch.Tensor, end: str, shape: torch.Size) -> MotionState:
        L = self._layout
        t = self._wrap_times(ids, times.to(self.dtype), end)
        length = self.lengths[ids]
        frame = t * self.fps[ids]
        f0 = torch.minimum(frame.long(), self._last_pair[ids])  # t >= 0, so long() is floor()
        alpha = (frame - f0.to(self.dtype)).clamp_(0.0, 1.0)[:, None]
        row = self._start[ids] + f0
        # index_select on the contiguous table copies whole rows (much faster than fancy indexing).
        x0 = self._table.index_select(0, row)
        x1 = self._table.index_select(0, row + 1)
        lin = torch.lerp(x0[:, L.lin], x1[:, L.lin], alpha)
        theta = x0[:, L.theta]
        inv_sin = x0[:, L.inv_sin]
        w0 = torch.sin((1.0 - alpha) * theta).mul_(inv_sin)
        w1 = torch.sin(alpha * theta).mul_(inv_sin).mul_(x0[:, L.sign])
        Q = L.num_quats
        quat = torch.addcmul(x0[:, L.quat].reshape(-1, Q, 4) * w0[..., None],
                             x1[:, L.quat].reshape(-1, Q, 4), w1[..., None])
        phase = t / length.clamp(min=1e-9)
        lead = tuple(shape)
        c, P, J = L.cols, L.num_points, L.num_joints
        return MotionState(
            root_pos=lin[:, c["root_pos"]].reshape(*lead, 3),
            root_quat=quat[:, 0].reshape(*lead, 4),
            root_lin_vel=lin[:, c["root_lin_vel"]].reshape(*lead, 3),
            root_ang_vel=lin[:, c["root_ang_vel"]].reshape(*lead, 3),
            joint_pos=lin[:, c["joint_pos"]].reshape(*lead, J),
            joint_vel=lin[:, c["joint_vel"]].reshape(*lead, J),
            body_pos=lin[:, c["body_pos"]].reshape(*lead, P, 3),
            body_quat=quat[:, 1:].reshape(*lead, P, 4),
            body_lin_vel=lin[:, c["body_lin_vel"]].reshape(*lead, P, 3),
            body_ang_vel=lin[:, c["body_ang_vel"]].reshape(*lead, P, 3),
            contact=lin[:, c["contact"]].reshape(*lead, 2),
            phase=phase.reshape(lead),
        )

    def sample_times(self, motion_ids: torch.Tensor, generator: torch.Generator | None = None,
                     truncate: float = 0.0) -> torch.Tensor:
        """(N,) start times uniform in ``[0, length - truncate]`` (0 when the motion is shorter)."""
        u = torch.rand(motion_ids.shape, generator=generator, device=self.device, dtype=self.dtype)
        return u * (self.lengths[motion_ids] - truncate).clamp(min=0.0)

    def sample_motions(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(n,) motion ids uniform over the library."""
        return torch.randint(self.num_motions, (n,), generator=generator, device=self.device)

    def __repr__(self) -> str:
        return (f"MotionLib({self.num_motions} motions, {len(self.skill_names)} skills, robot={self.robot}, "
                f"{int(self.num_frames.sum())} frames, device={self.device})")


def _collect(source, robot: str) -> list[RobotMotion]:
    """Expand a MotionLib source into motions (skills from manifest, key or file name)."""
    from rpgkit.motionlib.io import import_motions

    if isinstance(source, RobotMotion):
        return [source]
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if path.is_dir():
            files = sorted(p for p in path.rglob("*") if p.suffix.lower() in MOTION_SUFFIXES and p.is_file())
            if not files:
                raise MotionFormatError(path, None, f"folder has no motion files ({', '.join(MOTION_SUFFIXES)})")
            return [m for f in files for m in import_motions(f)]
        if path.suffix.lower() in (".yaml", ".yml"):
            return _read_manifest(path)
        return import_motions(path)
    out: list[RobotMotion] = []
    for item in source:
        out.extend(_collect(item, robot))
    return out


def _read_manifest(path: Path) -> list[RobotMotion]:
    """``motions: [{file: ..., skill: ...}]`` (or plain file strings), paths relative to the manifest."""
    import yaml

    from rpgkit.motionlib.io import import_motions

    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise MotionFormatError(path, None, f"not valid YAML ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("motions"), list) or not doc["motions"]:
        raise MotionFormatError(path, "motions", "expected a non-empty list `motions: [{file: ..., skill: ...}]`")
    out = []
    for i, entry in enumerate(doc["motions"]):
        entry = {"file": entry} if isinstance(entry, str) else entry
        if not isinstance(entry, dict) or "file" not in entry:
            raise MotionFormatError(path, f"motions[{i}]", "expected {file: ..., skill: ...}")
        unknown = sorted(set(entry) - {"file", "skill", "name"})
        if unknown:
            raise MotionFormatError(path, f"motions[{i}]", f"unknown keys {unknown}; valid: ['file', 'skill', 'name']")
        f = (path.parent / str(entry["file"])).resolve()
        if not f.is_file():
            raise MotionFormatError(path, f"motions[{i}].file", f"{f} not found")
        for m in import_motions(f):
            meta = dict(m.meta, name=entry["name"]) if "name" in entry else m.meta
            out.append(replace(m, skill=str(entry.get("skill") or m.skill), meta=meta))
    return out
