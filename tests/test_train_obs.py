"""Observation layout (actor 715 / critic 836) and the term functions on hand-made states."""

from __future__ import annotations

import math

import pytest
import torch

from rpgkit.robot import load_robot
from rpgkit.tracking.observations import (
    ActorObsBuilder,
    CriticObsBuilder,
    RobotState,
    actor_layout,
    critic_layout,
    projected_gravity,
)
from rpgkit.tracking.rotations import quat_mul, quat_rotate, yaw_quat


@pytest.fixture(scope="module")
def robot():
    return load_robot("g1_23dof", default_pose="pbhc")


class Ref:
    def __init__(self, joint_pos, joint_vel, body_pos):
        self.joint_pos, self.joint_vel, self.body_pos = joint_pos, joint_vel, body_pos


def random_state(N, g, J=23):
    q = torch.randn(N, 4, generator=g)
    q = q / q.norm(dim=-1, keepdim=True)
    return RobotState(root_pos=torch.randn(N, 3, generator=g), root_quat=q, root_lin_vel=torch.randn(N, 3, generator=g),
                      root_ang_vel=torch.randn(N, 3, generator=g), joint_pos=torch.randn(N, J, generator=g),
                      joint_vel=torch.randn(N, J, generator=g), body_pos=torch.randn(N, 27, 3, generator=g),
                      body_quat=torch.randn(N, 27, 4, generator=g), body_lin_vel=torch.randn(N, 27, 3, generator=g),
                      body_ang_vel=torch.randn(N, 27, 3, generator=g), last_actions=torch.randn(N, J, generator=g))


def random_ref(N, g, K=None, J=23):
    lead = (N,) if K is None else (N, K)
    return Ref(torch.randn(*lead, J, generator=g), torch.randn(*lead, J, generator=g),
               torch.randn(*lead, 27, 3, generator=g))


def offsets(layout):
    out, o = {}, 0
    for name, size in layout:
        out[name] = slice(o, o + size)
        o += size
    return out


def test_layout_sizes_match_the_paper_table():
    a, c = actor_layout(23), critic_layout(23)
    assert sum(s for _, s in a) == 715
    assert sum(s for _, s in c) == 836
    sizes = dict(a)
    assert [sizes[k] for k in ("joint_pos", "joint_vel", "root_ang_vel", "projected_gravity", "actions", "phase")] == [
        23, 23, 3, 3, 23, 1]
    assert sum(s for n, s in a if n.startswith("history/")) == 76 * 4
    assert (sizes["ref_body_pos"], sizes["future_joint_pos"], sizes["future_body_pos"]) == (81, 46, 162)
    extra = dict(c[len(a):])
    assert extra == {"root_lin_vel_history": 15, "body_pos_diff": 81, "base_com_offset": 3, "link_mass_scale": 22}


def test_actor_terms_land_in_their_slots_and_history_shifts(robot):
    g = torch.Generator().manual_seed(0)
    b = ActorObsBuilder(robot, 3)
    s, ref, fut = random_state(3, g), random_ref(3, g), random_ref(3, g, K=2)
    phase = torch.tensor([0.1, 0.5, 0.9])
    b.reset(torch.arange(3), s, phase)
    o1 = b(s, ref, fut, phase)
    assert o1.shape == (3, 715) and b.dim == 715
    sl = offsets(b.layout)
    dq = torch.as_tensor(robot.default_joint_pos, dtype=torch.float32)
    torch.testing.assert_close(o1[:, sl["joint_pos"]], s.joint_pos - dq)
    torch.testing.assert_close(o1[:, sl["joint_vel"]], s.joint_vel * 0.05)
    torch.testing.assert_close(o1[:, sl["root_ang_vel"]], s.root_ang_vel * 0.25)
    torch.testing.assert_close(o1[:, sl["projected_gravity"]], projected_gravity(s.root_quat))
    torch.testing.assert_close(o1[:, sl["actions"]], s.last_actions)
    torch.testing.assert_close(o1[:, sl["phase"]], phase[:, None])
    torch.testing.assert_close(o1[:, sl["ref_joint_pos"]], ref.joint_pos - dq)
    torch.testing.assert_close(o1[:, sl["future_joint_pos"]], (fut.joint_pos - dq).reshape(3, -1))
    # After reset the history holds the first frame; one step later t-1 is the previous frame.
    torch.testing.assert_close(o1[:, sl["history/t-1/joint_pos"]], s.joint_pos - dq)
    s2 = random_state(3, g)
    o2 = b(s2, ref, fut, phase)
    torch.testing.assert_close(o2[:, sl["history/t-1/joint_pos"]], s.joint_pos - dq)
    torch.testing.assert_close(o2[:, sl["history/t-2/joint_vel"]], s.joint_vel * 0.05)
    torch.testing.assert_close(o2[:, sl["joint_pos"]], s2.joint_pos - dq)


def test_reference_points_are_robot_heading_relative(robot):
    """Turning and moving the whole scene (robot + reference) leaves the observation unchanged."""
    g = torch.Generator().manual_seed(1)
    s, ref, fut = random_state(2, g), random_ref(2, g), random_ref(2, g, K=2)
    phase = torch.zeros(2)
    yaw = torch.full((2,), 0.7)
    qz, shift = yaw_quat(yaw), torch.tensor([3.0, -2.0, 0.0])

    def move(p):
        q = qz
        while q.dim() < p.dim():
            q = q.unsqueeze(1)
        return quat_rotate(q.expand(*p.shape[:-1], 4), p) + shift

    s2 = RobotState(**{**s.__dict__, "root_pos": move(s.root_pos), "root_quat": quat_mul(qz, s.root_quat),
                       "body_pos": move(s.body_pos)})
    ref2 = Ref(ref.joint_pos, ref.joint_vel, move(ref.body_pos))
    fut2 = Ref(fut.joint_pos, fut.joint_vel, move(fut.body_pos))
    a, b = ActorObsBuilder(robot, 2), ActorObsBuilder(robot, 2)
    a.reset(torch.arange(2), s, phase)
    b.reset(torch.arange(2), s2, phase)
    torch.testing.assert_close(a(s, ref, fut, phase), b(s2, ref2, fut2, phase), atol=1e-4, rtol=1e-4)
    ca, cb = CriticObsBuilder(robot, 2), CriticObsBuilder(robot, 2)
    s2.root_lin_vel = quat_rotate(qz, s.root_lin_vel)
    ca.reset(torch.arange(2), s, phase)
    cb.reset(torch.arange(2), s2, phase)
    torch.testing.assert_close(ca(s, ref, fut, phase), cb(s2, ref2, fut2, phase), atol=1e-4, rtol=1e-4)


def test_critic_privileged_terms_and_noise(robot):
    g = torch.Generator().manual_seed(2)
    s, ref, fut = random_state(4, g), random_ref(4, g), random_ref(4, g, K=2)
    phase = torch.rand(4, generator=g)
    c = CriticObsBuilder(robot, 4)
    c.reset(torch.arange(4), s, phase)
    com, mass = torch.randn(4, 3, generator=g) * 0.01, 1 + 0.1 * torch.rand(4, 22, generator=g)
    o = c(s, ref, fut, phase, com, mass)
    assert o.shape == (4, 836)
    sl = offsets(c.layout)
    torch.testing.assert_close(o[:, sl["base_com_offset"]], com)
    torch.testing.assert_close(o[:, sl["link_mass_scale"]], mass)
    # Actor noise: bounded by the configured amplitudes, zero on actions/phase; the critic is clean.
    from rpgkit.tracking.observations import ObsConfig

    noisy = ActorObsBuilder(robot, 4, ObsConfig(noise_scale=1.0), generator=torch.Generator().manual_seed(3))
    clean = ActorObsBuilder(robot, 4)
    d = noisy.proprio(s, phase) - clean.proprio(s, phase)
    assert 0 < d[:, :23].abs().max() <= 0.01 + 1e-6
    assert 0.01 < d[:, 23:46].abs().max() <= 1.0 * 0.05 + 1e-6
    assert d[:, 52:].abs().max() == 0
    assert not math.isnan(float(o.sum()))


def test_outside_builder_reproduces_the_env_observation():
    """The evaluator's path (RobotState + reference_frames + ActorObsBuilder) gives the env's 715 values."""
    import dataclasses

    from _train_helpers import tiny_cfg, two_skill_lib

    from rpgkit.sim import DomainRandConfig
    from rpgkit.tracking import ActorObsBuilder, ObsConfig, reference_frames
    from rpgkit.train.env import TrackingEnv

    lib = two_skill_lib()
    cfg = tiny_cfg(p_trans=0.0, p_jump=0.0)
    cfg = dataclasses.replace(cfg, obs=ObsConfig(noise_scale=0.0), domain_rand=DomainRandConfig(enabled=False))
    env = TrackingEnv(lib, cfg)
    outside = ActorObsBuilder(env.robot, env.num_envs)
    ref, fut = reference_frames(lib, env.motion_id, env.ref_time, env.dt)
    outside.reset(torch.arange(env.num_envs), env.robot_state(), ref.phase)
    torch.testing.assert_close(outside(env.robot_state(), ref, fut, ref.phase), env.get_observations()["policy"])
    for _ in range(5):
        obs, _, dones, _ = env.step((env._ref.joint_pos - env.default_q) / 0.25)
        assert not dones.any()
        ref, fut = reference_frames(lib, env.motion_id, env.ref_time, env.dt)
        torch.testing.assert_close(outside(env.robot_state(), ref, fut, ref.phase), obs["policy"])
    env.close()
