"""``load_policy``: the one entry point from a policy spec (command line, manifest) to a runnable policy.

``load_policy(spec)`` turns a string into a :class:`~rpgkit.policy.interface.Policy`:

- ``asap:PATH`` or an ``.onnx`` without rpgkit metadata: an ASAP/HumanoidVerse tracking expert
  (380-value actor observation, :mod:`rpgkit.policy.asap`);
- a ``.pt`` rpgkit expert checkpoint / gated bundle (file or folder), or an ``.onnx`` with rpgkit
  metadata (:mod:`rpgkit.policy.onnx`): a :class:`~rpgkit.policy.tracking_policy.TrackingPolicy`
  (the 715-value training observation, clips re-anchored under the robot at each skill start);
- ``zero``: action 0, i.e. hold the default pose with the training gains (falls without balance);
- ``hold``: track the reference joint angles with the stiff ``hold`` PD preset (a PD-only stance);
- ``frozen:SPEC``: the policy of SPEC always shown its clip's first frame (a stand-still control).

Where the reference clips come from differs: a gated bundle carries its clips; an expert observes the
evaluation's clip of its skill (the clip it is scored against), and its run's ``config.yaml`` clips only
when no clips are given; an ONNX export always uses the evaluation's clips (matched to the metadata's
skills by name).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from rpgkit.errors import RpgkitError
from rpgkit.policy.asap import AsapTrackingPolicy
from rpgkit.policy.checkpoint import checked_expert_checkpoint, folder_checkpoint
from rpgkit.policy.gating import BUNDLE_KIND
from rpgkit.policy.interface import FrozenReferencePolicy, Policy, ReferenceHoldPolicy, ZeroActionPolicy
from rpgkit.policy.onnx import OnnxPolicy, read_onnx_metadata, read_onnx_props
from rpgkit.policy.tracking_policy import TrackingPolicy, load_tracking_policy, policy_file, tracking_policy_from
from rpgkit.robot import Robot, load_robot
from rpgkit.safe_load import load_checkpoint
from rpgkit.tracking.observations import actor_layout

BUILTIN_POLICIES = ("zero", "hold")


def load_policy(spec: str, robot: Robot | None = None, motions: list | None = None) -> Policy:
    """A policy from a spec: ``asap:PATH``, ``PATH.onnx``, ``PATH.pt`` (or a run folder), ``zero``, ``hold``
    or ``frozen:SPEC``.

    ``motions`` are the evaluation's reference clips (``RobotMotion`` with ``skill`` names) for rpgkit
    policies that do not carry their own (ONNX exports, experts outside their run folder).
    """
    robot = robot if robot is not None else load_robot("g1_23dof")
    if spec == "zero":
        return ZeroActionPolicy(robot)
    if spec == "hold":
        return ReferenceHoldPolicy(robot)
    if spec.startswith("frozen:"):
        return FrozenReferencePolicy(load_policy(spec.removeprefix("frozen:"), robot, motions))
    force_asap = spec.startswith("asap:")
    path = Path(spec.removeprefix("asap:"))
    if path.is_dir() and not force_asap and (folder_checkpoint(path) or folder_checkpoint(path / "gating")):
        return load_rpgkit_checkpoint(path, motions)
    if not path.is_file():
        raise RpgkitError(
            f"policy {spec!r}: file {path} not found; expected asap:PATH, PATH.onnx, PATH.pt or one of "
            f"{list(BUILTIN_POLICIES)}"
        )
    if path.suffix == ".onnx":
        meta = {} if force_asap else read_onnx_props(path)
        if force_asap or not any(k.startswith("rpgkit") for k in meta):
            return AsapTrackingPolicy(path)
        return load_rpgkit_onnx(path, motions)
    if force_asap:
        raise RpgkitError(f"policy {spec!r}: asap: expects an .onnx file, got {path.suffix!r}")
    if path.suffix in (".pt", ".pth"):
        return load_rpgkit_checkpoint(path, motions)
    raise RpgkitError(f"policy {spec!r}: unsupported file type {path.suffix!r}; expected .onnx or .pt")


def _relabel(motions, skill: str):
    return [replace(m, skill=skill) for m in motions]


def _pick_motions(motions, skills: tuple[str, ...], what: str):
    by_name = {m.skill: m for m in motions or []}
    missing = [s for s in skills if s not in by_name]
    if missing:
        raise RpgkitError(f"{what}: no reference clip for skills {missing}; the evaluation's skills are "
                          f"{sorted(by_name)} (name the --motions skills after the policy's)")
    return [by_name[s] for s in skills]


def load_rpgkit_checkpoint(path: str | Path, motions=None):
    """An rpgkit expert checkpoint or gated bundle (``.pt`` file or folder) as an evaluator policy.

    Args:
        motions: the evaluation's reference clips (``RobotMotion`` with ``skill`` set). An expert observes
            the clip it is scored against: with exactly one clip that one whatever its name, with several
            the clip named like the expert's skill. Without clips it takes its run's (``config.yaml``).
            A gated bundle always observes the clips it carries.
    """
    path = Path(path)
    if not motions:
        return load_tracking_policy(path)
    f = policy_file(path)
    head = load_checkpoint(f, "policy checkpoint") if f.is_file() else None
    if head is None:
        return load_tracking_policy(path)  # the loader's own error for a missing file
    if not isinstance(head, dict) or head.get("kind") == BUNDLE_KIND:
        return tracking_policy_from(f, head)  # a bundle observes its own clips (or the loader's error)
    # Not the run's config: that names a manifest by path, and the file may have changed since training
    # (the scored clip and the observed clip would then differ without a word).
    skill = str(checked_expert_checkpoint(head, f)["skill"])
    chosen = _relabel(motions, skill) if len(motions) == 1 else _pick_motions(motions, (skill,), str(path))
    return tracking_policy_from(f, head, motions=chosen)


class _OnnxNet:
    """onnxruntime behind the torch call ``net(obs (1, D)) -> actions`` or ``(actions, gate_weights)``."""

    def __init__(self, runner, gated: bool) -> None:
        self.runner, self.gated = runner, gated

    def __call__(self, obs):
        outs = [torch.from_numpy(np.asarray(o, dtype=np.float32)) for o in self.runner.run(obs.numpy())]
        return (outs[0], outs[1]) if self.gated else outs[0]


def load_rpgkit_onnx(path: str | Path, motions=None):
    """An rpgkit-exported ONNX (``kind`` expert or gated) as an evaluator policy.

    The file carries gains, default pose, action scale, control period, observation layout and (for a
    gate) the skill order; the reference clips are the evaluation's ``motions``.
    """
    path = Path(path)
    meta = read_onnx_metadata(path)
    if meta.kind not in ("expert", "gated"):
        raise RpgkitError(f"{path}: an rpgkit {meta.kind!r} policy cannot track a clip; "
                          "rpgkit eval runs kinds ['expert', 'gated']")
    gated = meta.kind == "gated"
    expected = sum(s for _, s in actor_layout(len(meta.joint_names))) + (len(meta.skills) if gated else 0)
    if meta.obs_dim != expected:
        raise RpgkitError(f"{path}: observation layout of {meta.obs_dim} values; the rpgkit tracking "
                          f"observation has {expected} ({'715 + task one-hot' if gated else '715'})")
    if not motions:
        raise RpgkitError(f"{path}: an ONNX policy needs the evaluation's reference clips")
    if gated:
        skills = tuple(meta.skills)
        chosen = _pick_motions(motions, skills, str(path))
    else:
        skill = str(meta.extra.get("skill") or (motions[0].skill if len(motions) == 1 else ""))
        chosen = _relabel(motions, skill) if len(motions) == 1 else _pick_motions(motions, (skill,), str(path))
        skills = (skill,)
    return TrackingPolicy(
        _OnnxNet(OnnxPolicy(path, meta), gated), chosen, skills, meta.robot, meta.kp, meta.kd,
        meta.default_joint_pos, meta.action_scale, gated, path.stem, control_dt=meta.control_dt,
    )
