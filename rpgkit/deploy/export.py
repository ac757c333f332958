"""Export a trained rpgkit run (gated bundle, or one expert) to a self-describing ONNX file."""

from __future__ import annotations

import os
from pathlib import Path

import torch

from rpgkit.errors import RpgkitError, UnknownNameError
from rpgkit.policy.checkpoint import ExpertPolicy, folder_checkpoint, load_expert_checkpoint
from rpgkit.policy.gating import BUNDLE_KIND, load_gated_bundle
from rpgkit.policy.onnx import PolicyMetadata, export_onnx, onnx_parity
from rpgkit.policy.tracking_policy import exportable
from rpgkit.robot import load_robot
from rpgkit.safe_load import load_checkpoint


def export_run(
    run_dir: str | os.PathLike, out: str | os.PathLike, skill: str | None = None, check: bool = True
) -> tuple[Path, PolicyMetadata, float]:
    """Write ``out`` from a gating run / bundle, or from expert ``skill`` of an expert run.

    Returns ``(path, metadata, max |ONNX - torch|)`` (the error is NaN when ``check`` is False). The
    gated export takes ``[S_t (715), c_t (N)]`` and returns ``actions`` (23) and ``gate_weights`` (2N).
    """
    run_dir = Path(run_dir)
    if skill is not None:
        root = run_dir / "experts"
        names = sorted(p.name for p in root.iterdir() if folder_checkpoint(p)) if root.is_dir() else []
        if skill not in names:
            raise UnknownNameError(f"expert (in {root})", skill, names)
        ck = load_expert_checkpoint(root / skill)
        policy, d, kind, skills = ExpertPolicy(ck), ck, "expert", (skill,)
        layout = [tuple(x) for x in ck["obs_layout"]["policy"]]
    else:
        f = run_dir
        if run_dir.is_dir():
            f = folder_checkpoint(run_dir / "gating")
            if f is None:
                raise RpgkitError(f"{run_dir}: no gating/latest.pt or policy.pt; for an expert run pass --skill NAME")
        head = load_checkpoint(f, "policy checkpoint")
        if not (isinstance(head, dict) and head.get("kind") == BUNDLE_KIND):
            raise RpgkitError(f"{f}: not a gated bundle; for an expert checkpoint export its run with --skill")
        policy, d = load_gated_bundle(f)
        kind, skills = "gated", policy.skills
        layout = [tuple(x) for x in d["obs_layout"]["policy"]] + [("task_onehot", len(skills))]
    robot = load_robot(d["robot"])
    meta = PolicyMetadata(
        kind=kind,
        robot=d["robot"],
        joint_names=tuple(d["joint_names"]),
        kp=tuple(float(x) for x in d["kp"]),
        kd=tuple(float(x) for x in d["kd"]),
        default_joint_pos=tuple(float(x) for x in d["default_joint_pos"]),
        action_scale=float(d["action_scale"]),
        obs_terms=tuple((str(n), int(s)) for n, s in layout),
        skills=tuple(skills),
        effort_limit=tuple(float(x) for x in robot.effort_limit),
        extra={
            "source": str(run_dir),
            "git_revision": d.get("git_revision", "unknown"),
            "iteration": int(d.get("iteration", 0)),
        },
    )
    net, outputs = exportable(policy)
    path = export_onnx(net, meta, out, output_names=outputs)
    err = float("nan")
    if check:
        g = torch.Generator().manual_seed(0)
        obs = torch.randn(64, meta.obs_dim, generator=g)
        if kind == "gated":
            n = len(skills)
            obs[:, -n:] = torch.nn.functional.one_hot(torch.arange(64) % n, n).float()
        err = onnx_parity(net, path, obs)
        if not err < 1e-5:
            raise RpgkitError(f"{path}: ONNX output differs from torch by {err:.3g} (> 1e-5)")
    return path, meta, err
