"""The Unitree G1: names, limits, gains, default pose, and MuJoCo / Pinocchio models."""

from rpgkit.robot import g1
from rpgkit.robot.model import (
    ACTUATOR_MODES,
    MjIndices,
    Robot,
    RobotConfig,
    default_qpos,
    g1_urdf_path,
    load_robot,
)

__all__ = [
    "ACTUATOR_MODES",
    "MjIndices",
    "Robot",
    "RobotConfig",
    "default_qpos",
    "g1",
    "g1_urdf_path",
    "load_robot",
]
