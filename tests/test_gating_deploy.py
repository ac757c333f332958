"""Gated bundle as one runnable policy: the training observation outside the env, ONNX export parity."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_gating_policy import SKILLS, expert_checkpoint

from rpgkit.motionlib import load_motion
from rpgkit.policy.checkpoint import ExpertPolicy
from rpgkit.policy.gating import GatedPolicy, save_gated_bundle
from rpgkit.policy.interface import PolicyInput
from rpgkit.policy.onnx import PolicyMetadata, export_onnx, onnx_parity, read_onnx_metadata
from rpgkit.policy.tracking_policy import exportable, load_tracking_policy


@pytest.fixture(scope="module")
def bundle(tmp_path_factory, robot23):
    from dataclasses import replace
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    punch = load_motion(repo / "datasets/samples/punch_keyframed.npz")
    motions = [replace(punch, skill=s) for s in SKILLS]
    ckpts = [expert_checkpoint(s, i, robot23) for i, s in enumerate(SKILLS)]
    torch.manual_seed(5)
    pol = GatedPolicy([ExpertPolicy(c) for c in ckpts])
    with torch.no_grad():
        for p in pol.gate.parameters():
            p.normal_(0, 0.05)
    path = save_gated_bundle(tmp_path_factory.mktemp("gate") / "latest.pt", pol, ckpts, motions)
    return pol, path, punch


def _inp(robot, t, skill, last=None):
    return PolicyInput(
        time=t,
        skill=skill,
        joint_pos=robot.default_joint_pos + 0.01,
        joint_vel=np.zeros(23),
        root_pos=np.array([0.5, -0.2, 0.78]),
        root_quat=np.array([0.96, 0, 0, 0.28]),
        root_lin_vel_b=np.zeros(3),
        root_ang_vel_b=np.array([0, 0, 0.1]),
        projected_gravity=np.array([0, 0, -1.0]),
        last_action=np.zeros(23) if last is None else last,
    )


def test_bundle_runs_as_one_policy(bundle, robot23):
    pol, path, _ = bundle
    tp = load_tracking_policy(path)
    assert tp.gated and tp.skills == SKILLS and tuple(tp.control.joint_names) == robot23.joint_names
    out = tp.act(_inp(robot23, 0.0, 2))
    assert out.action.shape == (23,) and out.gate_weights.shape == (8,)
    assert np.isclose(out.gate_weights[:4].sum(), 1) and np.isclose(out.gate_weights[4:].sum(), 1)
    # the output is exactly the gated policy on the observation the adapter built
    tp.reset()
    obs, k = tp.observation(_inp(robot23, 0.0, 2))
    assert k == 2 and obs.shape == (1, 715 + 4) and obs[0, 715 + 2] == 1.0
    with torch.no_grad():
        a, w = pol(obs)
    assert np.allclose(out.action, a[0].numpy(), atol=1e-6) and np.allclose(out.gate_weights, w[0].numpy())
    # the clip is anchored under the robot: the reference points are relative to the root, heading frame
    ref_body = obs[0, 76 * 5 + 46 : 76 * 5 + 46 + 81].reshape(27, 3)
    assert float(ref_body[0].norm()) < 0.2  # reference pelvis near the robot's pelvis


def test_gated_onnx_export_parity(bundle, robot23, tmp_path):
    pol, path, _ = bundle
    net, outputs = exportable(pol)
    layout = [tuple(x) for x in pol.obs_layout["policy"]] + [("task_onehot", 4)]
    meta = PolicyMetadata.for_robot(robot23, kind="gated", obs_terms=layout, skills=SKILLS)
    onnx_path = export_onnx(net, meta, tmp_path / "gated.onnx", output_names=outputs)
    obs = torch.cat([torch.randn(32, 715), torch.nn.functional.one_hot(torch.arange(32) % 4, 4).float()], -1)
    assert onnx_parity(net, onnx_path, obs) < 1e-5
    with torch.no_grad():
        a, w = pol(obs)
        a2, w2 = net(obs)
    assert torch.allclose(a, a2, atol=1e-6) and torch.allclose(w, w2, atol=1e-7)
    assert read_onnx_metadata(onnx_path).skills == SKILLS
