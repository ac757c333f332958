"""Each reward term on hand-made states, and PBHC's adaptive sigma rule."""

from __future__ import annotations

import math

import pytest
import torch

from rpgkit.tracking.rotations import yaw_quat
from rpgkit.train import rewards as R


def test_tracking_errors_are_mean_squared():
    q_ref = torch.zeros(2, 4)
    q = torch.tensor([[0.1, 0.0, 0.0, 0.0], [0.2, -0.2, 0.0, 0.4]])
    torch.testing.assert_close(R.err_joint_pos(q, q_ref), torch.tensor([0.01 / 4, (0.04 + 0.04 + 0.16) / 4]))
    torch.testing.assert_close(R.err_max_joint_pos(q, q_ref), torch.tensor([0.1, 0.4]))
    p_ref = torch.zeros(1, 2, 3)
    p = torch.tensor([[[0.3, 0.4, 0.0], [0.0, 0.0, 0.0]]])  # 0.5 m off for one of two points
    torch.testing.assert_close(R.err_body_pos(p, p_ref), torch.tensor([0.25 / 2]))


def test_body_rotation_error_is_squared_angle():
    ref = yaw_quat(torch.zeros(1, 3))
    cur = yaw_quat(torch.tensor([[0.0, 0.5, -1.0]]))
    torch.testing.assert_close(R.err_body_rot(cur, ref), torch.tensor([(0.25 + 1.0) / 3]), atol=1e-6, rtol=1e-6)
    # q and -q are the same rotation
    torch.testing.assert_close(R.err_body_rot(-ref, ref), torch.zeros(1), atol=1e-6, rtol=0)


def test_limit_indicators_count_joints_beyond_soft_limits():
    lower, upper = torch.tensor([-1.0, -1.0, 0.0]), torch.tensor([1.0, 1.0, 2.0])
    q = torch.tensor([[0.0, 0.96, 1.0], [-0.99, 0.5, 1.99], [0.0, 0.0, 1.0]])
    assert R.joint_pos_limits(q, lower, upper, 0.95).tolist() == [1.0, 2.0, 0.0]
    vel = torch.tensor([10.0, 10.0, 10.0])
    qd = torch.tensor([[9.6, -9.6, 0.0], [9.4, 0.0, 0.0]])
    assert R.joint_vel_limits(qd, vel, 0.95).tolist() == [2.0, 0.0]
    tau = torch.tensor([[85.0, 0.0, -90.0], [84.0, 0.0, 0.0]])
    assert R.torque_limits(tau, torch.full((3,), 100.0), 0.85).tolist() == [2.0, 0.0]


def test_foot_terms():
    force = torch.tensor([[[0.0, 0.0, 500.0], [0.0, 300.0, 400.0]], [[0.0, 0.0, 0.5], [0.0, 0.0, 0.0]]])
    torch.testing.assert_close(R.feet_contact_forces(force, 400.0), torch.tensor([100.0 + 100.0, 0.0]))
    vel = torch.tensor([[[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]], [[3.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    # slip counts only loaded feet (|F| > 1 N): both feet of world 0, none of world 1
    torch.testing.assert_close(R.feet_slip(vel, force, 1.0), torch.tensor([1.0 + 4.0, 0.0]))
    first = torch.tensor([[True, False], [False, False]])
    air = torch.tensor([[0.5, 1.0], [0.2, 0.2]])
    torch.testing.assert_close(R.feet_air_time(first, air, 0.3), torch.tensor([0.2, 0.0]))
    torch.testing.assert_close(R.torque_l2(torch.tensor([[3.0, 4.0]])), torch.tensor([25.0]))


def test_adaptive_sigma_follows_pbhc_rule_per_skill():
    sig = R.AdaptiveSigma(2, {"a": 1.0, "b": 0.5}, alpha=0.1)
    skill = torch.tensor([0, 0, 1])
    errors = {"a": torch.tensor([0.2, 0.4, 5.0]), "b": torch.tensor([0.0, 0.0, 0.0])}
    r = sig(skill, errors)
    # skill 0: ema_a = 0.9 * 1.0 + 0.1 * 0.3 = 0.93 -> sigma 0.93; skill 1: ema_a = 0.9 + 0.5 = 1.4 -> stays 1.0
    assert sig.sigma[0, 0].item() == pytest.approx(0.93)
    assert sig.sigma[1, 0].item() == pytest.approx(1.0)
    assert sig.ema[1, 0].item() == pytest.approx(1.4)
    assert sig.sigma[0, 1].item() == pytest.approx(0.45)
    torch.testing.assert_close(r["a"], torch.exp(-torch.tensor([0.2 / 0.93, 0.4 / 0.93, 5.0])))
    torch.testing.assert_close(r["b"], torch.ones(3))
    # sigma never grows, even when errors blow up
    for _ in range(50):
        sig(skill, {"a": torch.full((3,), 100.0), "b": torch.full((3,), 100.0)})
    assert sig.sigma[0, 0].item() == pytest.approx(0.93)
    frozen = R.AdaptiveSigma(1, {"a": 1.0}, alpha=0.1, enabled=False)
    frozen(torch.zeros(2, dtype=torch.long), {"a": torch.zeros(2)})
    assert frozen.sigma.item() == 1.0


def test_paper_weights_are_the_defaults():
    w = R.RewardConfig().weights
    assert w["body_pos"] == 2.0 and w["upper_body_pos"] == 4.0 and w["termination"] == -300.0
    assert w["feet_slip"] == -3.0 and w["collision"] == -30.0 and w["alive"] == 0.8 and w["torque"] == -1e-6
    assert set(R.TRACKING_TERMS) <= set(w) and not math.isnan(sum(w.values()))


def test_names_weights_and_sigmas_all_come_from_the_term_table():
    rows = R.REWARD_TABLE
    assert R.REWARD_TERMS == tuple(t.name for t in rows) and len(set(R.REWARD_TERMS)) == len(rows)
    assert R.RewardConfig().weights == {t.name: t.expert_weight for t in rows}
    assert R.GATING_REWARD_WEIGHTS == {t.name: t.gating_weight for t in rows}
    assert R.TRACKING_TERMS == tuple(R.RewardConfig().sigma0) == tuple(t.name for t in rows if t.sigma0 is not None)
    assert all((t.group == R.TRACKING) == (t.sigma0 is not None) for t in rows)
    assert set(R.PENALTY_TERMS) == {t.name for t in rows if t.group == R.PENALTY}
    # penalties are the negative weights besides the termination penalty (the curriculum scales them)
    assert all(t.expert_weight <= 0 and t.gating_weight < 0 for t in rows if t.group == R.PENALTY)
    assert [t.name for t in rows if t.group == R.TERMINATION] == ["termination"]
    from rpgkit.train.env import PENALTY_TERMS, REWARD_TERMS

    assert REWARD_TERMS == R.REWARD_TERMS and PENALTY_TERMS == R.PENALTY_TERMS
