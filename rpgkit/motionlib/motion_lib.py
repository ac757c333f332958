"""``MotionLib``: many reference motions, queried in batches on the training path (torch).

At load every motion is converted to the library's G1 variant, its 27 tracked points are computed
once by our FK (``RobotMotion.with_bodies``) and its velocities once by finite differences; all
frames of all motions are then packed into two float tables on ``device``. A query turns
``(motion_id, time)`` into a frame pair by arithmetic and reads it with two ``embedding_bag`` calls
(gather + weighted sum in one pass): one lerps the vector part (positions, velocities, joints,
contact), the other evaluates slerp of every quaternion as a short polynomial in the blend weight
whose coefficients per frame pair were fitted at load (exact to below float32 resolution). So the
query path has no Python loop over environments, no FK and no trigonometry.

Memory: 291 + 108 (K + 1) floats per frame (23-DOF; K, the slerp polynomial degree, is 5-7 on real
clips), i.e. about 4 KB per frame in float32.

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
import torch.nn.functional as F

from rpgkit.errors import MotionFormatError, RpgkitError, UnknownNameError
from rpgkit.motionlib.derive import angular_velocity, foot_contact, linear_velocity
from rpgkit.motionlib.manifest import MANIFEST_SUFFIXES, MOTION_SUFFIXES
from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.robot import g1

END_MODES = ("clamp", "loop")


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
    """Columns of the packed per-frame vector table (everything that is linearly interpolated)."""

    def __init__(self, num_joints: int, num_points: int) -> None:
        J, P = num_joints, num_points
        # The root is tracked point 0 (the pelvis): its pose and velocities are that point's.
        sizes = [("joint_pos", J), ("joint_vel", J), ("body_pos", 3 * P), ("body_lin_vel", 3 * P),
                 ("body_ang_vel", 3 * P), ("contact", 2)]
        self.cols: dict[str, slice] = {}
        c = 0
        for name, n in sizes:
            self.cols[name] = slice(c, c + n)
            c += n
        self.lin_width = c
        self.num_quats = P
        self.num_joints, self.num_points = J, P


def slerp_tangents(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each frame pair (t, t+1) of (T, Q, 4) unit quats: the angle theta between q[t] and the
    sign-aligned q[t+1] (short way round) and the unit quaternion ``q_perp`` orthogonal to q[t] with
    ``q[t+1] = cos(theta) q[t] + sin(theta) q_perp`` (up to sign). The last frame gets theta 0."""
    dot = np.sum(q[:-1] * q[1:], axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q[1:], q[1:])
    dot = np.abs(dot)
    perp = q1 - dot * q[:-1]
    norm = np.linalg.norm(perp, axis=-1, keepdims=True)
    perp = np.where(norm > 1e-12, perp / np.maximum(norm, 1e-12), 0.0)
    theta = np.arctan2(norm, dot)[..., 0]  # better conditioned than arccos(dot) near 0
    return (np.concatenate([theta, np.zeros_like(theta[:1])]),
            np.concatenate([perp, np.zeros_like(perp[:1])]))


def slerp_series(q: np.ndarray, perp: np.ndarray, theta: np.ndarray, tol: float,
                 max_order: int = 16) -> np.ndarray:
    """Slerp as a polynomial in the blend ``a`` in [0, 1]: ``cos(a t) q + sin(a t) q_perp ~= sum_k
    a^k C_k``, the lowest degree K whose fit of cos and sin (least squares on Chebyshev nodes,
    checked on a dense grid) is within ``tol`` for every angle t.

    Shapes: q, perp (F, Q, 4), theta (F, Q) -> (F, K+1, Q, 4). The error bound holds for any angle
    (t <= pi/2 after sign alignment) and is far below float32 resolution at the default ``tol``.
    """
    nodes = 0.5 - 0.5 * np.cos(np.pi * (np.arange(64) + 0.5) / 64)
    dense = np.linspace(0.0, 1.0, 257)
    # The fit error grows with the angle: checking a grid of angles up to the largest is enough.
    probe = np.linspace(0.0, float(theta.max(initial=0.0)), 65)
    for K in range(1, max_order + 1):
        fit = np.linalg.pinv(nodes[:, None] ** np.arange(K + 1))  # (K+1, nodes)
        V = dense[:, None] ** np.arange(K + 1)
        err = max(np.abs(V @ (fit @ f(nodes[:, None] * probe)) - f(dense[:, None] * probe)).max()
                  for f in (np.cos, np.sin))
        if err <= tol:
            break
    else:
        raise RpgkitError(f"slerp series: no polynomial of degree <= {max_order} reaches {tol} (error {err})")
    flat_t, flat_q, flat_p = theta.reshape(-1), q.reshape(-1, 4), perp.reshape(-1, 4)
    out = np.empty((flat_t.shape[0], K + 1, 4))
    for i in range(0, flat_t.shape[0], 65536):  # chunks bound the (nodes, angles) temporaries
        j = slice(i, i + 65536)
        c_cos, c_sin = fit @ np.cos(nodes[:, None] * flat_t[j]), fit @ np.sin(nodes[:, None] * flat_t[j])
        out[j] = c_cos.T[..., None] * flat_q[j, None] + c_sin.T[..., None] * flat_p[j, None]
    return np.ascontiguousarray(out.reshape(*theta.shape, K + 1, 4).transpose(0, 2, 1, 3))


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
        for m in _progress(motions, "MotionLib: forward kinematics"):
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
        vecs, rots, starts = [], [], []
        start = 0
        for m in self.motions:
            starts.append(start)
            start += m.num_frames
            vec, rot = self._pack(m)
            vecs.append(vec)
            rots.append(rot)
        # One padding row so the (frame, frame + 1) pair of the very last frame stays in bounds.
        vec = np.concatenate(vecs)
        vec = np.concatenate([vec, vec[-1:]])
        quats, perp, theta = (np.concatenate([r[i] for r in rots]) for i in range(3))
        # Slerp as a short power series in the blend weight, exact to below the dtype's resolution
        # (theta <= pi/2 after sign alignment, so K stays small): the whole quaternion part of a
        # query is then one embedding_bag, like the vector part.
        tol = 1e-8 if self.dtype == torch.float32 else 1e-13  # float32 resolution at 1 is 6e-8
        coef = slerp_series(quats, perp, theta, tol)
        self._slerp_order = coef.shape[1] - 1
        coef = np.concatenate([coef, coef[-1:]]).reshape(-1, 4 * quats.shape[1])
        to = dict(device=self.device)
        self._vec = torch.as_tensor(vec, dtype=self.dtype, **to).contiguous()
        self._quat_coef = torch.as_tensor(coef, dtype=self.dtype, **to).contiguous()
        self._powers = torch.arange(self._slerp_order + 1, **to)
        self.num_frames = torch.tensor([m.num_frames for m in self.motions], dtype=torch.long, **to)
        self.fps = torch.tensor([m.fps for m in self.motions], dtype=self.dtype, **to)
        self.lengths = torch.tensor([m.duration for m in self.motions], dtype=self.dtype, **to)
        self._start = torch.tensor(starts, dtype=torch.long, **to)
        self._motion_float = torch.stack([self.lengths, self.fps], dim=1).contiguous()
        self._motion_long = torch.stack([self._start, (self.num_frames - 2).clamp(min=0)], dim=1).contiguous()
        self._skill_index = torch.tensor([self.skill_names.index(s) for s in self.skills], dtype=torch.long, **to)

    def _pack(self, m: RobotMotion) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """One motion's frames as rows of the packed table (velocities derived here)."""
        L = self._layout
        T, P = m.num_frames, L.num_points
        body_quat = m.body_quat_w / np.linalg.norm(m.body_quat_w, axis=-1, keepdims=True)
        if m.contact is not None:
            contact = m.contact
        else:
            feet = [self.body_names.index(n) for n in g1.FEET_BODY_NAMES]
            contact = foot_contact(m.body_pos_w[:, feet], m.fps)
        if self.body_names[0] != "pelvis" or np.abs(m.body_pos_w[:, 0] - m.root_pos).max() > 1e-9:
            raise RpgkitError("MotionLib: tracked point 0 must be the pelvis at the root")
        quats = body_quat
        theta, perp = slerp_tangents(quats)
        vec = np.empty((T, L.lin_width))
        c = L.cols
        vec[:, c["joint_pos"]] = m.joint_pos
        vec[:, c["joint_vel"]] = linear_velocity(m.joint_pos, m.fps)
        vec[:, c["body_pos"]] = m.body_pos_w.reshape(T, 3 * P)
        vec[:, c["body_lin_vel"]] = linear_velocity(m.body_pos_w, m.fps).reshape(T, 3 * P)
        vec[:, c["body_ang_vel"]] = angular_velocity(body_quat, m.fps).reshape(T, 3 * P)
        vec[:, c["contact"]] = contact
        return vec, (quats, perp, theta)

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
    def _wrap_times(self, times: torch.Tensor, length: torch.Tensor, end: str) -> torch.Tensor:
        if end == "clamp":
            return torch.minimum(times.clamp(min=0.0), length)
        if end == "loop":
            return torch.remainder(times, length.clamp(min=1e-9))
        raise UnknownNameError("end mode", end, END_MODES)

    def phase(self, motion_ids: torch.Tensor, times: torch.Tensor, end: str = "clamp") -> torch.Tensor:
        """(N,) progress through each motion in [0, 1] (``end`` as in :meth:`query`)."""
        length = self.lengths[motion_ids]
        return self._wrap_times(times.to(self.dtype), length, end) / length.clamp(min=1e-9)

    def query(self, motion_ids: torch.Tensor, times: torch.Tensor, end: str = "clamp") -> MotionState:
        """Interpolated reference state of motion ``motion_ids[i]`` at ``times[i]`` seconds.

        Args:
            motion_ids: (N,) long on ``device``.
            times: (N,) float seconds; outside ``[0, length]`` they are clamped or wrapped (``end``).
            end: ``"clamp"`` (hold the last frame) or ``"loop"`` (wrap around).
        """
        if motion_ids.dim() != 1 or times.shape != motion_ids.shape:
            raise RpgkitError(f"MotionLib.query: expected motion_ids (N,) and times (N,), got "
                              f"{tuple(motion_ids.shape)} and {tuple(times.shape)}")
        return self._query(motion_ids, times.to(self.dtype)[:, None], end, times.shape)

    def query_future(self, motion_ids: torch.Tensor, times: torch.Tensor, steps: Sequence[int] = (1, 2),
                     dt: float = 0.02, end: str = "clamp") -> MotionState:
        """States at ``times + k * dt`` for each ``k`` in ``steps``: every field gets a K axis after N."""
        offsets = torch.as_tensor(steps, dtype=self.dtype, device=self.device) * dt
        t = times.to(self.dtype)[:, None] + offsets[None, :]
        return self._query(motion_ids, t, end, t.shape)

    def _query(self, ids: torch.Tensor, times: torch.Tensor, end: str, shape: torch.Size) -> MotionState:
        """``times`` (N, K) for the N motions ``ids`` (N,); per-motion values are gathered once per env."""
        L = self._layout
        per_f = self._motion_float.index_select(0, ids)  # (N, 2): length, fps
        per_i = self._motion_long.index_select(0, ids)  # (N, 2): first row, last frame pair
        length = per_f[:, :1]
        t = self._wrap_times(times, length, end)
        frame = t * per_f[:, 1:]
        f0 = torch.minimum(frame.long(), per_i[:, 1:])  # t >= 0, so long() is floor()
        alpha = (frame - f0.to(self.dtype)).clamp_(0.0, 1.0).reshape(-1, 1)
        row = (per_i[:, :1] + f0).reshape(-1)
        phase = t / length.clamp(min=1e-9)
        # Vector part: embedding_bag gathers both rows of the pair and sums them with the lerp
        # weights in one pass (no (N, 2, width) temporary), which is the bulk of the work.
        rows = torch.stack([row, row + 1], dim=1)
        lin = F.embedding_bag(rows, self._vec, per_sample_weights=torch.cat([1.0 - alpha, alpha], dim=1),
                              mode="sum")
        # Quaternions: sum_k alpha^k C_k over the pair's K+1 series rows (slerp, see slerp_series).
        # Root fields are views of tracked point 0 (the pelvis).
        K = self._slerp_order
        powers = torch.cat([torch.ones_like(alpha), alpha.expand(-1, K)], dim=1).cumprod_(dim=1)  # alpha^k
        quat = F.embedding_bag(row[:, None] * (K + 1) + self._powers, self._quat_coef,
                               per_sample_weights=powers, mode="sum")
        quat = quat.view(-1, L.num_quats, 4)
        lead = tuple(shape)
        c, P, J = L.cols, L.num_points, L.num_joints
        return MotionState(
            root_pos=lin[:, c["body_pos"]][:, :3].reshape(*lead, 3),
            root_quat=quat[:, 0].reshape(*lead, 4),
            root_lin_vel=lin[:, c["body_lin_vel"]][:, :3].reshape(*lead, 3),
            root_ang_vel=lin[:, c["body_ang_vel"]][:, :3].reshape(*lead, 3),
            joint_pos=lin[:, c["joint_pos"]].reshape(*lead, J),
            joint_vel=lin[:, c["joint_vel"]].reshape(*lead, J),
            body_pos=lin[:, c["body_pos"]].reshape(*lead, P, 3),
            body_quat=quat.reshape(*lead, P, 4),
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


def _progress(items: Sequence, what: str):
    """Iterate with a rich progress bar on stderr when there is enough to wait for."""
    if len(items) < 16:
        return items
    from rich.console import Console
    from rich.progress import track

    return track(items, description=what, console=Console(stderr=True), transient=True)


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
            return [m for f in _progress(files, f"reading {path}") for m in import_motions(f)]
        if path.suffix.lower() in MANIFEST_SUFFIXES:
            return _read_manifest(path)
        return import_motions(path)
    out: list[RobotMotion] = []
    for item in source:
        out.extend(_collect(item, robot))
    return out


def _read_manifest(path: Path) -> list[RobotMotion]:
    """The clips of a manifest (:mod:`rpgkit.motionlib.manifest`), each as its entry asks: named after
    its ``skill``, its sliding feet removed at load with ``feet: clean``
    (:func:`rpgkit.motionlib.feet.clean_feet`)."""
    from rpgkit.motionlib.feet import apply_feet_mode
    from rpgkit.motionlib.io import import_motions
    from rpgkit.motionlib.manifest import read_manifest

    out = []
    for i, entry in enumerate(read_manifest(path)):
        for m in import_motions(entry.file):
            meta = dict(m.meta, name=entry.name) if entry.name else m.meta
            m = replace(m, skill=entry.skill or m.skill, meta=meta)
            out.append(apply_feet_mode(m, entry.feet, path, f"motions[{i}].feet"))
    return out
