"""Expert and gating training with RPG randomization: the tracking env, reward terms, configs and the
PPO runners. Checkpoint formats and networks live in ``rpgkit.policy``, observation terms in
``rpgkit.tracking``."""

from rpgkit.train.config import EnvConfig, PPOConfig, RPGConfig, TrainConfig

__all__ = ["EnvConfig", "PPOConfig", "RPGConfig", "TrainConfig"]
