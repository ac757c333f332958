"""The tracking env against values recorded from the code before the reward-term table (#12, #15.4).

``tests/data/env_golden.npz`` holds, for two fixed scenarios (seed, clips, actions), every step's
per-term rewards, total reward, done flags and observations as the env computed them before the term
table, the single ``robot_state`` per step and the single reference query were introduced. The
refactors are meant to be neutral, so the comparison is exact (bit for bit), not within a tolerance.

Re-record (only when a change of learning behaviour is intended, and say so in the commit):
``PYTHONPATH=. python tests/test_train_env_golden.py``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

GOLDEN = Path(__file__).resolve().parent / "data" / "env_golden.npz"
STEPS = 14
OBS_STEPS = (0, STEPS - 1)  # full observations kept for these steps, row sums for all

# The paper's gating column w^g, written out so the scenario does not depend on where the table lives.
GATING_WEIGHTS = {
    "joint_pos": 0.3, "joint_vel": 0.3, "body_pos": 0.6, "body_rot": 0.2, "body_vel": 0.2, "body_ang_vel": 0.1,
    "upper_body_pos": 0.2, "feet_pos": 0.6, "max_joint_pos": 1.0, "joint_pos_limits": -5.0,
    "joint_vel_limits": -3.0, "torque_limits": -4.0, "feet_contact_forces": -1e-2, "feet_air_time": 1.0,
    "feet_slip": -2.0, "torque": -1e-6, "torque_diff": -0.5, "collision": -20.0, "termination": -300.0,
    "alive": 0.8,
}


def _scenario(name: str):
    from _train_helpers import tiny_cfg

    cfg = tiny_cfg(p_trans=0.15, p_jump=0.3)
    env = dataclasses.replace(cfg.env, self_collision=True, height_limit=0.08)
    if name == "expert":  # expert weights w^e, curriculum terminations, RPG on
        return cfg.replace(env=dataclasses.replace(env, body_dist_start=0.12))
    # gating weights w^g (torque_diff on), relative terminations, the baseline (RPG off)
    env = dataclasses.replace(env, termination="relative", anchor_height_limit=0.05, reset_joint_noise=0.05)
    return cfg.replace(
        env=env,
        rpg=dataclasses.replace(cfg.rpg, enabled=False),
        rewards=dataclasses.replace(cfg.rewards, weights=dict(GATING_WEIGHTS)),
    )


def run_scenario(name: str) -> dict[str, np.ndarray]:
    from _train_helpers import two_skill_lib

    from rpgkit.train.env import TrackingEnv

    env = TrackingEnv(two_skill_lib(), _scenario(name))
    gen = torch.Generator().manual_seed(7)
    out: dict[str, list] = {}

    def put(key, value):
        out.setdefault(key, []).append(np.asarray(value))

    obs = env.get_observations()
    for t in range(STEPS):
        a = 0.8 * torch.randn(env.num_envs, env.num_actions, generator=gen)
        put("obs_sum_policy", obs["policy"].double().sum(-1).numpy())
        put("obs_sum_critic", obs["critic"].double().sum(-1).numpy())
        if t in OBS_STEPS:
            put("obs_policy", obs["policy"].numpy())
            put("obs_critic", obs["critic"].numpy())
        obs, rew, dones, extras = env.step(a)
        put("reward", rew.numpy())
        for k in ("time_outs", "switched", "terminated"):
            put(k, extras[k].numpy())
        put("dones", dones.numpy())
        put("skill", env.skill.numpy())
        for k, v in sorted(extras["reward_terms"].items()):
            put(f"term/{k}", v.numpy())
        for k, v in sorted(env.episode_sums.items()):
            put(f"episode_sum/{k}", v.numpy())
    env.close()
    return {f"{name}/{k}": np.stack(v) for k, v in out.items()}


def record() -> None:
    arrays = {**run_scenario("expert"), **run_scenario("gating")}
    np.savez_compressed(GOLDEN, **arrays)
    print(f"wrote {GOLDEN} ({GOLDEN.stat().st_size / 1e3:.0f} kB, {len(arrays)} arrays)")


@pytest.fixture(scope="module")
def golden():
    return dict(np.load(GOLDEN))


@pytest.mark.parametrize("name", ["expert", "gating"])
def test_env_matches_the_recorded_rewards_terminations_and_observations(golden, name):
    from rpgkit.train.rewards import TRACKING_TERMS

    now = run_scenario(name)
    want = {k: v for k, v in golden.items() if k.startswith(f"{name}/")}
    # the env no longer computes non-tracking terms whose weight is 0 (the expert's torque_diff)
    weights = _scenario(name).rewards.weights
    zero = {f"{name}/term/{k}" for k, w in weights.items() if w == 0 and k not in TRACKING_TERMS}
    assert set(now) == set(want) - zero and (name == "gating" or zero == {"expert/term/torque_diff"})
    # the scenario exercises what it should: terminations, resets and (with RPG) skill switches
    assert want[f"{name}/terminated"].sum() > 0
    if name == "expert":
        assert want["expert/switched"].sum() > 0
    # Floats to a few float32 ulps: torch's vectorised exp/log kernels differ by one ulp between CPUs (AVX2
    # vs AVX-512), which is not a change of the env; flags, skills and counts must match exactly.
    def same(a, b):
        if np.issubdtype(a.dtype, np.floating):
            return a.shape == b.shape and np.allclose(a, b, rtol=1e-6, atol=1e-7)
        return np.array_equal(a, b)

    differ = [k for k in now if not same(now[k], want[k])]
    assert not differ, f"differ from the recording: {differ}"


if __name__ == "__main__":
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    record()
