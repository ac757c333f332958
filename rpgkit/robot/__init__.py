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
from rpgkit.robot.state import RobotMeasurement, projected_gravity_wxyz, quat_rotate_inverse_wxyz

__all__ = [
    "ACTUATOR_MODES",
    "MjIndices",
    "Robot",
    "RobotConfig",
    "RobotMeasurement",
    "default_qpos",
    "g1",
    "g1_urdf_path",
    "load_robot",
    "projected_gravity_wxyz",
    "quat_rotate_inverse_wxyz",
]
