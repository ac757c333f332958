"""The observation term tables give the same vectors, bit for bit, as the pre-table builders did.

``tests/data/obs_reference.npz`` was written by the four position-aligned lists (layout, noise, scale,
``proprio()``) this table replaced, on the fixed state below (``torch.manual_seed`` streams).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from rpgkit.robot import load_robot
from rpgkit.tracking.observations import (
    PROPRIO_TERMS,
    REFERENCE_TERMS,
    ActorObsBuilder,
    CriticObsBuilder,
    ObsConfig,
    RobotState,
    actor_layout,
    critic_layout,
)

REFERENCE = Path(__file__).resolve().parent / "data" / "obs_reference.npz"


class Ref:
    def __init__(self, joint_pos, joint_vel, body_pos):
        self.joint_pos, self.joint_vel, self.body_pos = joint_pos, joint_vel, body_pos


def fixed(N=3, J=23):
    g = torch.Generator().manual_seed(1234)
    q = torch.randn(N, 4, generator=g)
    q = q / q.norm(dim=-1, keepdim=True)
    st = RobotState(root_pos=torch.randn(N, 3, generator=g), root_quat=q, root_lin_vel=torch.randn(N, 3, generator=g),
                    root_ang_vel=torch.randn(N, 3, generator=g), joint_pos=torch.randn(N, J, generator=g),
                    joint_vel=torch.randn(N, J, generator=g), body_pos=torch.randn(N, 27, 3, generator=g),
                    body_quat=torch.randn(N, 27, 4, generator=g), body_lin_vel=torch.randn(N, 27, 3, generator=g),
                    body_ang_vel=torch.randn(N, 27, 3, generator=g), last_actions=torch.randn(N, J, generator=g))
    ref = Ref(torch.randn(N, J, generator=g), torch.randn(N, J, generator=g), torch.randn(N, 27, 3, generator=g))
    fut = Ref(torch.randn(N, 2, J, generator=g), torch.randn(N, 2, J, generator=g),
              torch.randn(N, 2, 27, 3, generator=g))
    return st, ref, fut, torch.rand(N, generator=g)


@pytest.fixture(scope="module")
def old():
    return dict(np.load(REFERENCE))


@pytest.fixture(scope="module")
def robot():
    return load_robot("g1_23dof", default_pose="pbhc")


def test_layouts_are_the_old_ones(old):
    for key, layout in (("actor", actor_layout(23)), ("critic", critic_layout(23))):
        assert [n for n, _ in layout] == old[f"{key}_layout_names"].tolist()
        assert [s for _, s in layout] == old[f"{key}_layout_sizes"].tolist()
    assert sum(s for _, s in actor_layout(23)) == 715 and sum(s for _, s in critic_layout(23)) == 836
    assert [t.name for t in PROPRIO_TERMS + REFERENCE_TERMS] == [n for n, _ in actor_layout(23) if "/" not in n]


def test_actor_and_critic_vectors_are_bit_identical(old, robot):
    st, ref, fut, phase = fixed()
    a = ActorObsBuilder(robot, 3)
    a.reset(torch.arange(3), st, phase)
    np.testing.assert_array_equal(a(st, ref, fut, phase).numpy(), old["actor_clean"])
    np.testing.assert_array_equal(a(st, ref, fut, phase * 0.5).numpy(), old["actor_clean_step2"])  # history
    an = ActorObsBuilder(robot, 3, ObsConfig(), generator=torch.Generator().manual_seed(7))
    an.reset(torch.arange(3), st, phase)
    np.testing.assert_array_equal(an(st, ref, fut, phase).numpy(), old["actor_noisy"])
    np.testing.assert_array_equal(an._noise.numpy(), old["actor_noise"])
    np.testing.assert_array_equal(an._scale.numpy(), old["actor_scale"])
    c = CriticObsBuilder(robot, 3, ObsConfig())
    c.reset(torch.arange(3), st, phase)
    g2 = torch.Generator().manual_seed(99)
    com, mass = torch.randn(3, 3, generator=g2), torch.rand(3, 22, generator=g2)
    np.testing.assert_array_equal(c(st, ref, fut, phase, com, mass).numpy(), old["critic"])
    np.testing.assert_array_equal(c._noise.numpy(), old["critic_noise"])
    np.testing.assert_array_equal(c._scale.numpy(), old["critic_scale"])
