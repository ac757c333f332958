"""rpgkit experts and gated bundles as runnable policies outside training (sim2sim, pipeline, export).

:class:`TrackingPolicy` implements the evaluator's policy interface (``rpgkit.policy.interface``:
``act(PolicyInput) -> PolicyOutput``, ``control``, ``reset``) for

- one expert checkpoint (``experts/<skill>/latest.pt``): it tracks its own skill's clip;
- a gated bundle (``gating/latest.pt``): ``PolicyInput.skill`` sets the task one-hot ``c_t`` and picks
  the reference clip; the output carries the gate weights ``[w^u, w^l]``.

It builds the exact 715-value training observation with the training code
(``ActorObsBuilder`` + ``reference_frames``) from the clips stored with the policy: ``PolicyInput.time``
is the robot's time on the clip (the frame it must reach is ``time + dt``). When a skill starts (new
skill index, or the clock goes back) the clip is re-anchored under the robot (heading + xy) as the
env does at an RPG transition; the observation history carries over between skills of one gate, and
restarts on :meth:`TrackingPolicy.reset`.

:func:`exportable` turns either into a plain ``nn.Module`` on tensors for ONNX export.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
import yaml
from torch import nn

from rpgkit.errors import RpgkitError
from rpgkit.motionlib import MotionLib
from rpgkit.motionlib.ground import grounded_library
from rpgkit.policy.checkpoint import ExpertPolicy, check_trained_clips, checked_expert_checkpoint, folder_checkpoint
from rpgkit.policy.gating import BUNDLE_KIND, GatedPolicy, checked_bundle, gated_policy, motion_from_record
from rpgkit.policy.interface import ControlSpec, PolicyOutput
from rpgkit.robot import load_robot
from rpgkit.run_paths import resolve_stored
from rpgkit.safe_load import load_checkpoint
from rpgkit.tracking.frames import anchor_offsets, reference_frames
from rpgkit.tracking.observations import ActorObsBuilder, RobotState
from rpgkit.tracking.rotations import quat_rotate


class _ExportableExpert(nn.Module):
    def __init__(self, expert) -> None:
        super().__init__()
        self.net = expert.actor.as_onnx(verbose=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class _ExportableGated(nn.Module):
    """``obs (B, 715 + N) -> (actions (B, J), gate_weights (B, 2N))`` with tensors only."""

    def __init__(self, policy) -> None:
        super().__init__()
        self.experts = nn.ModuleList([e.actor.as_onnx(verbose=False) for e in policy.experts])
        self.gate = policy.gate
        self.obs_dim = policy.obs_dim
        self.register_buffer("upper_ids", policy.upper_ids.clone())
        self.register_buffer("lower_ids", policy.lower_ids.clone())

    def forward(self, obs: torch.Tensor):
        s = obs[:, : self.obs_dim]
        ea = torch.stack([e(s) for e in self.experts], dim=1)
        w = self.gate(obs)
        up = torch.einsum("bn,bnj->bj", w[:, 0], ea[:, :, self.upper_ids])
        lo = torch.einsum("bn,bnj->bj", w[:, 1], ea[:, :, self.lower_ids])
        J = ea.shape[-1]
        # scatter the two halves back into joint order (index_put keeps the graph ONNX-friendly)
        out = torch.zeros(obs.shape[0], J, dtype=obs.dtype)
        out = out.index_copy(1, self.upper_ids, up).index_copy(1, self.lower_ids, lo)
        return out, w.reshape(obs.shape[0], -1)


def exportable(policy) -> tuple[nn.Module, tuple[str, ...]]:
    """A tensor-only module for ONNX export and its output names."""
    if isinstance(policy, GatedPolicy):
        return _ExportableGated(policy).eval(), ("actions", "gate_weights")
    return _ExportableExpert(policy).eval(), ("actions",)


class TrackingPolicy:
    """An rpgkit expert or gated bundle behind the evaluator's ``Policy`` interface (module docstring)."""

    def __init__(
        self,
        net,
        motions: list,
        skills: tuple[str, ...],
        robot_variant: str,
        kp,
        kd,
        default_joint_pos,
        action_scale: float,
        gated: bool,
        name: str,
        control_dt: float = 0.02,
    ) -> None:
        self.net, self.gated, self.name, self.skills = net, gated, name, tuple(skills)
        self.robot = load_robot(robot_variant)
        self.control = ControlSpec(
            tuple(self.robot.joint_names),
            np.asarray(kp, float),
            np.asarray(kd, float),
            np.asarray(default_joint_pos, float),
            float(action_scale),
            control_dt,
        )
        if not motions:
            raise RpgkitError(f"policy {name!r} carries no reference motions; it cannot build its observation")
        self.lib = MotionLib(motions, robot=robot_variant)
        missing = [s for s in self.skills if s not in self.lib.skill_names]
        if missing:
            raise RpgkitError(f"policy {name!r}: no reference motion for skills {missing}")
        self.motion_of_skill = [int(self.lib.motion_ids_of_skill(s)[0]) for s in self.skills]
        robot_for_obs = _with_default(self.robot, self.control.default_joint_pos)
        self.builder = ActorObsBuilder(robot_for_obs, 1)
        self.reset()

    @property
    def num_skills(self) -> int:
        return len(self.skills)

    def clip_duration(self, skill: int) -> float:
        return float(self.lib.lengths[self.motion_of_skill[skill]])

    def reset(self) -> None:
        self._fresh = True
        self._skill = -1
        self._last_time = float("inf")
        self._yaw = torch.zeros(1)
        self._shift = torch.zeros(1, 2)

    def _state(self, inp):
        f = lambda x: torch.as_tensor(np.asarray(x, dtype=np.float32))[None]  # noqa: E731
        quat = f(inp.root_quat)
        return RobotState(
            root_pos=f(inp.root_pos),
            root_quat=quat,
            root_lin_vel=quat_rotate(quat, f(inp.root_lin_vel_b)),
            root_ang_vel=f(inp.root_ang_vel_b),
            joint_pos=f(inp.joint_pos),
            joint_vel=f(inp.joint_vel),
            last_actions=f(inp.last_action),
        )

    def observation(self, inp) -> tuple[torch.Tensor, int]:
        """``(obs (1, 715 [+ N]), skill index)`` for ``inp``; advances the observation history."""
        k = int(inp.skill) if self.gated else 0
        if not 0 <= k < self.num_skills:
            raise RpgkitError(f"policy {self.name!r}: skill index {k} out of range; skills: {list(self.skills)}")
        state = self._state(inp)
        mid = torch.tensor([self.motion_of_skill[k]])
        if k != self._skill or inp.time < self._last_time - 1e-9:  # a skill (re)starts: anchor its clip
            first = self.lib.query(mid, torch.zeros(1))
            self._yaw, self._shift = anchor_offsets(state.root_pos, state.root_quat, first.root_pos, first.root_quat)
            self._skill = k
        self._last_time = float(inp.time)
        t = torch.tensor([float(inp.time)])
        ref, fut = reference_frames(self.lib, mid, t, self.control.control_dt, self._yaw, self._shift)
        if self._fresh:
            self.builder.reset(torch.tensor([0]), state, ref.phase)
            self._fresh = False
        obs = self.builder(state, ref, fut, ref.phase)
        if self.gated:
            obs = torch.cat([obs, torch.nn.functional.one_hot(torch.tensor([k]), self.num_skills).float()], dim=-1)
        return obs, k

    def act(self, inp):
        obs, _ = self.observation(inp)
        with torch.no_grad():
            out = self.net(obs)
        a, w = out if isinstance(out, tuple) else (out, None)
        a = np.clip(a[0].numpy().astype(np.float64), -self.control.action_clip, self.control.action_clip)
        return PolicyOutput(a, self.control.joint_target(a), None if w is None else w[0].numpy().astype(np.float64))


def _with_default(robot, default_joint_pos):
    """``robot`` with another default pose (the obs builder reads only joint count and default pose)."""
    return replace(robot, default_joint_pos=np.asarray(default_joint_pos, dtype=np.float64), _cache={})


def policy_file(path: str | os.PathLike) -> Path:
    """The checkpoint a policy path names: the file itself, or a run or expert folder's ``gating/``
    checkpoint, else its own ``latest.pt`` / ``policy.pt`` (``latest.pt`` when there is none, to report)."""
    path = Path(path)
    if not path.is_dir():
        return path
    return folder_checkpoint(path / "gating") or folder_checkpoint(path) or path / "latest.pt"


def load_tracking_policy(path: str | os.PathLike, motions=None, ground_motions: bool = False) -> TrackingPolicy:
    """A :class:`TrackingPolicy` from a gated bundle or an expert checkpoint (file or folder).

    Expert checkpoints do not store their clip: pass ``motions`` (manifest/folder/file or RobotMotion
    list) or keep the expert run's ``config.yaml`` with a ``motions`` entry next to ``experts/``.
    The run's own clips are grounded as training grounded them; ``ground_motions`` does the same to
    the caller's ``motions`` (raw files, e.g. ``deploy --motions``).
    """
    path = Path(path)
    f = policy_file(path)
    if not f.is_file():
        raise RpgkitError(
            f"{path}: no policy checkpoint (expected a .pt file, gating/latest.pt, gating/policy.pt, latest.pt "
            "or policy.pt)"
        )
    return tracking_policy_from(f, load_checkpoint(f, "policy checkpoint"), motions, ground_motions)


def tracking_policy_from(f: Path, head, motions=None, ground_motions: bool = False) -> TrackingPolicy:
    """:func:`load_tracking_policy` for a checkpoint ``head`` already read from file ``f`` (read once)."""
    if isinstance(head, dict) and head.get("kind") == BUNDLE_KIND:
        policy, d = gated_policy(checked_bundle(head, f))
        ms = [motion_from_record(r) for r in d["motions"]]
        return TrackingPolicy(
            policy,
            ms,
            policy.skills,
            d["robot"],
            d["kp"],
            d["kd"],
            d["default_joint_pos"],
            d["action_scale"],
            True,
            f"gated({','.join(policy.skills)})",
        )
    ck = checked_expert_checkpoint(head, f)
    expert = ExpertPolicy(ck)
    # The clips as the expert was trained on them: grounded like `rpgkit train` grounds them (its default).
    # A caller's clips are taken as they are (the evaluator's are already prepared) unless ground_motions.
    ground, from_run, run_motions = True, motions is None, None
    for cfg_path in (f.parent.parent.parent / "config.yaml", f.parent.parent / "config.yaml"):
        if (from_run or ground_motions) and cfg_path.is_file():
            run = yaml.safe_load(cfg_path.read_text()) or {}
            ground = bool(((run.get("config") or {}).get("env") or {}).get("ground_reference", True))
            if run.get("motions"):
                if from_run:
                    motions = resolve_stored(run["motions"], cfg_path.parent)  # stored relative to the run
                    run_motions = f"{cfg_path}'s motions ({motions})"
                break
    ground = ground and (from_run or ground_motions)
    if motions is None:
        raise RpgkitError(
            f"{f}: expert {expert.skill!r} needs its reference motion; pass motions=... "
            "(or store `motions:` in the run's config.yaml)"
        )
    lib = MotionLib.load(motions, robot=expert.robot)
    if ground:
        lib = grounded_library(lib)
    ms = [m for m in lib.motions if m.skill == expert.skill]
    if run_motions:
        check_trained_clips(ck, ms, str(f), run_motions)
    return TrackingPolicy(
        expert,
        ms,
        (expert.skill,),
        expert.robot,
        ck["kp"],
        ck["kd"],
        ck["default_joint_pos"],
        ck["action_scale"],
        False,
        expert.skill,
    )
