"""Gating policy: softmax per body half, exact one-hot blending, frozen experts, gradients only in the gate."""

from __future__ import annotations

import pytest
import torch

from rpgkit.errors import RpgkitError
from rpgkit.policy.checkpoint import ExpertPolicy, build_actor
from rpgkit.policy.gating import (
    GatedPolicy,
    GatingNetwork,
    check_experts_compatible,
    load_gated_bundle,
    mix_expert_actions,
    save_gated_bundle,
)
from rpgkit.tracking.observations import actor_layout

SKILLS = ("jump", "punch", "sword", "kick")


def expert_checkpoint(skill: str, seed: int, robot23, hidden=(64, 32)) -> dict:
    """An expert checkpoint in the training engineer's format with random (non-trivial) weights."""
    torch.manual_seed(seed)
    layout = actor_layout(23)
    obs_dim = sum(s for _, s in layout)
    actor, _ = build_actor(obs_dim, 23, hidden, "elu", 1.0, True)
    with torch.no_grad():
        for p in actor.parameters():
            p.add_(0.1 * torch.randn_like(p))
    return {
        "actor_state_dict": actor.state_dict(),
        "obs_layout": {"policy": layout, "critic": layout},
        "joint_names": list(robot23.joint_names),
        "skill": skill,
        "kp": robot23.kp.tolist(),
        "kd": robot23.kd.tolist(),
        "action_scale": 0.25,
        "default_joint_pos": robot23.default_joint_pos.tolist(),
        "robot": "g1_23dof",
        "config": {},
        "iteration": 0,
        "actor_hidden_dims": list(hidden),
        "activation": "elu",
    }


@pytest.fixture(scope="module")
def ckpts(robot23):
    return [expert_checkpoint(s, i, robot23) for i, s in enumerate(SKILLS)]


@pytest.fixture
def gated(ckpts):
    torch.manual_seed(7)
    pol = GatedPolicy([ExpertPolicy(c) for c in ckpts])
    with torch.no_grad():  # a non-uniform gate
        for p in pol.gate.parameters():
            p.normal_(0, 0.05)
    return pol


def _obs(batch: int, pol: GatedPolicy, skill: int = 1) -> torch.Tensor:
    s = torch.randn(batch, pol.obs_dim, generator=torch.Generator().manual_seed(3))
    return torch.cat([s, pol.task_onehot(torch.full((batch,), skill))], dim=-1)


def test_weights_per_body_half_sum_to_one(gated):
    a, w = gated(_obs(32, gated))
    assert a.shape == (32, 23) and w.shape == (32, 8)
    assert torch.allclose(w[:, :4].sum(-1), torch.ones(32), atol=1e-6)  # upper: w^{u,1..N}
    assert torch.allclose(w[:, 4:].sum(-1), torch.ones(32), atol=1e-6)  # lower: w^{l,1..N}
    assert (w > 0).all() and w.std() > 0  # a real softmax, not constant


def test_one_hot_gate_gives_that_experts_action_exactly(gated):
    obs = _obs(16, gated)
    experts = gated.expert_actions(obs)
    for m in range(4):
        w = torch.zeros(16, 2, 4)
        w[:, :, m] = 1.0
        mixed = mix_expert_actions(experts, w, gated.upper_ids, gated.lower_ids)
        assert torch.equal(mixed, experts[:, m])
        assert torch.equal(mixed, gated.experts[m](obs[:, : gated.obs_dim]))
    # upper from expert 0, lower from expert 3: each half comes from its own expert
    w = torch.zeros(16, 2, 4)
    w[:, 0, 0], w[:, 1, 3] = 1.0, 1.0
    mixed = mix_expert_actions(experts, w, gated.upper_ids, gated.lower_ids)
    assert torch.equal(mixed[:, gated.upper_ids], experts[:, 0, gated.upper_ids])
    assert torch.equal(mixed[:, gated.lower_ids], experts[:, 3, gated.lower_ids])
    # a saturated softmax through the full module is one-hot to the last bit too
    with torch.no_grad():
        gated.gate.mlp[-1].weight.zero_()
        gated.gate.mlp[-1].bias.copy_(torch.tensor([0, 0, 200.0, 0, 0, 0, 200.0, 0]))
    a, w = gated(obs)
    assert torch.equal(a, experts[:, 2]) and torch.equal(w[:, 2], torch.ones(16))


def test_gradients_reach_only_the_gate(gated):
    a, w = gated(_obs(8, gated))
    (a.square().sum() + w[:, 0].sum()).backward()
    assert all(p.grad is None for p in gated.experts.parameters())
    assert all(not p.requires_grad for p in gated.experts.parameters())
    grads = [p.grad for p in gated.gate.parameters()]
    assert all(g is not None for g in grads) and sum(float(g.abs().sum()) for g in grads) > 0


def test_mismatched_experts_are_rejected(ckpts, robot23):
    good = [ExpertPolicy(c) for c in ckpts[:2]]
    check_experts_compatible(good)
    bad_order = dict(ckpts[1], joint_names=list(reversed(ckpts[1]["joint_names"])))
    with pytest.raises(RpgkitError, match=r"'punch' does not match expert 'jump' in joint_names.*index 0"):
        check_experts_compatible([good[0], ExpertPolicy(bad_order)])
    bad_robot = dict(ckpts[1], robot="g1_29dof")
    with pytest.raises(RpgkitError, match="in robot"):
        check_experts_compatible([good[0], ExpertPolicy(bad_robot)])
    layout = [tuple(x) for x in ckpts[1]["obs_layout"]["policy"]]
    layout[5], layout[4] = layout[4], layout[5]
    swapped = dict(ckpts[1], obs_layout={"policy": layout, "critic": layout})
    with pytest.raises(RpgkitError, match="obs_layout"):
        check_experts_compatible([good[0], ExpertPolicy(swapped)])
    with pytest.raises(RpgkitError, match="exactly one expert"):
        GatedPolicy([good[0], ExpertPolicy(ckpts[0])])


def test_bundle_round_trip(tmp_path, gated, ckpts):
    path = save_gated_bundle(tmp_path / "gate.pt", gated, ckpts)
    back, meta = load_gated_bundle(path)
    obs = _obs(4, gated)
    a0, w0 = gated(obs)
    a1, w1 = back(obs)
    assert torch.equal(a0, a1) and torch.equal(w0, w1)
    assert back.skills == SKILLS and meta["joint_names"][0] == "left_hip_pitch_joint"
    with pytest.raises(RpgkitError, match="not an rpgkit gated-policy bundle"):
        torch.save({"x": 1}, tmp_path / "other.pt")
        load_gated_bundle(tmp_path / "other.pt")


def test_uniform_gate_at_init(ckpts):
    pol = GatedPolicy([ExpertPolicy(c) for c in ckpts])
    _, w = pol(_obs(2, pol))
    assert torch.allclose(w, torch.full_like(w, 0.25))
    assert isinstance(pol.gate, GatingNetwork)
