"""Expert training with RPG randomization: the tracking env, observation/reward terms, the multi-expert
PPO runner and expert checkpoints (``load_expert``)."""

from rpgkit.train.checkpoint import ExpertPolicy, load_expert, load_experts
from rpgkit.train.config import EnvConfig, PPOConfig, RPGConfig, TrainConfig
from rpgkit.train.observations import ActorObsBuilder, CriticObsBuilder, ObsConfig, RobotState, reference_frames

__all__ = [
    "ActorObsBuilder",
    "CriticObsBuilder",
    "EnvConfig",
    "ExpertPolicy",
    "ObsConfig",
    "PPOConfig",
    "RPGConfig",
    "RobotState",
    "TrainConfig",
    "load_expert",
    "load_experts",
    "reference_frames",
]
