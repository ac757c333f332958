"""rpgkit's own policies (expert checkpoints, gated bundles, their ONNX exports) for the evaluator.

All of them run through ``rpgkit.train.gating_policy.TrackingPolicy``, which builds the exact 715-value
training observation (``ActorObsBuilder`` + ``reference_frames``) and re-anchors a clip under the robot
when a skill starts, as the training env does at an RPG transition. What differs is where the network
and the reference clips come from:

- a ``.pt`` expert / gated bundle: ``rpgkit.train``'s loader (bundles carry their clips; experts take
  them from their run's ``config.yaml``, else from the clips of this evaluation);
- an ``.onnx`` with rpgkit metadata (``rpgkit.deploy.export``): the network runs in onnxruntime and
  the clips are this evaluation's (matched to the metadata's skills by name).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from rpgkit.errors import RpgkitError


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
        motions: the evaluation's reference clips (``RobotMotion`` with ``skill`` set) for an expert
            whose run folder does not say which clip it was trained on. With exactly one clip it is
            used whatever its name; with several, the clip named like the expert's skill.
    """
    from rpgkit.train.checkpoint import load_expert_checkpoint
    from rpgkit.train.gating_policy import load_tracking_policy

    path = Path(path)
    try:
        return load_tracking_policy(path)
    except RpgkitError as exc:
        if "reference motion" not in str(exc) or not motions:
            raise
    from rpgkit.train.checkpoint import folder_checkpoint

    f = (folder_checkpoint(path) or path / "latest.pt") if path.is_dir() else path
    skill = str(load_expert_checkpoint(f)["skill"])
    chosen = _relabel(motions, skill) if len(motions) == 1 else _pick_motions(motions, (skill,), str(path))
    return load_tracking_policy(f, motions=chosen)


class _OnnxNet:
    """onnxruntime behind the torch call ``net(obs (1, D)) -> actions`` or ``(actions, gate_weights)``."""

    def __init__(self, runner, gated: bool) -> None:
        self.runner, self.gated = runner, gated

    def __call__(self, obs):
        import torch

        outs = [torch.from_numpy(np.asarray(o, dtype=np.float32)) for o in self.runner.run(obs.numpy())]
        return (outs[0], outs[1]) if self.gated else outs[0]


def load_rpgkit_onnx(path: str | Path, motions=None):
    """An rpgkit-exported ONNX (``kind`` expert or gated) as an evaluator policy.

    The file carries gains, default pose, action scale, control period, observation layout and (for a
    gate) the skill order; the reference clips are the evaluation's ``motions``.
    """
    from rpgkit.deploy.export import OnnxPolicy, read_onnx_metadata
    from rpgkit.train.gating_policy import TrackingPolicy
    from rpgkit.train.observations import actor_layout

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
