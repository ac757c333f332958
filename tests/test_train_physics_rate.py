"""The training env's physics step (env.sim_dt x env.decimation = the 20 ms control step)."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from _train_helpers import tiny_cfg, two_skill_lib

from rpgkit.errors import RpgkitError
from rpgkit.train.env import TrackingEnv


@pytest.fixture(scope="module")
def lib():
    return two_skill_lib()


def _env(lib, sim_dt: float, decimation: int) -> TrackingEnv:
    cfg = tiny_cfg(p_trans=0.0, p_jump=0.0)
    cfg = cfg.replace(env=dataclasses.replace(cfg.env, sim_dt=sim_dt, decimation=decimation, push=False),
                      domain_rand=dataclasses.replace(cfg.domain_rand, enabled=False))
    return TrackingEnv(lib, cfg)


def test_a_finer_physics_step_keeps_the_control_step_and_the_motion(lib):
    coarse, fine = _env(lib, 0.005, 4), _env(lib, 0.0025, 8)
    assert (coarse.sim.sim_dt, fine.sim.sim_dt) == (0.005, 0.0025)
    assert coarse.dt == pytest.approx(0.02) and fine.dt == pytest.approx(0.02)
    heights = []
    for env in (coarse, fine):
        for _ in range(25):  # 0.5 s of PD on the reference's joints from the reference's own start states
            env.step((env._ref.joint_pos - env.default_q) / env.robot.action_scale)
        s = env.robot_state()
        assert torch.isfinite(s.root_pos).all()
        heights.append(s.root_pos[:, 2])
        env.close()
    assert heights[0].min() > 0.5 and heights[1].min() > 0.5  # both still stand
    # the same control, integrated at two rates: the pelvis heights agree to a few cm
    assert (heights[0] - heights[1]).abs().max() < 0.05


def test_a_physics_step_that_breaks_the_50hz_control_step_is_refused(lib):
    with pytest.raises(RpgkitError, match=r"env.sim_dt 0.0025 s x env.decimation 4 must be the 20 ms control step"):
        _env(lib, 0.0025, 4)
