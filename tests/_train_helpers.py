"""Tiny training setups for the rpgkit.train tests (the repo's own keyframed punch sample, two skills)."""

from __future__ import annotations

import dataclasses
from dataclasses import replace
from pathlib import Path

from rpgkit.motionlib import MotionLib, load_motion
from rpgkit.train.config import EnvConfig, PPOConfig, RPGConfig, TrainConfig

SAMPLE = Path(__file__).resolve().parents[1] / "datasets/samples/punch_keyframed.npz"


def two_skill_lib() -> MotionLib:
    m = load_motion(SAMPLE)
    return MotionLib([replace(m, skill="punch"), replace(m, skill="punch_copy")])


def tiny_cfg(**rpg) -> TrainConfig:
    return TrainConfig(
        num_envs=8, iterations=1, seed=0, save_interval=1000,
        env=EnvConfig(self_collision=False, num_threads=1),
        rpg=dataclasses.replace(RPGConfig(), **rpg),
        ppo=PPOConfig(actor_hidden_dims=(32, 32), critic_hidden_dims=(32, 32), num_steps_per_env=4,
                      num_mini_batches=2, num_learning_epochs=2),
    )
