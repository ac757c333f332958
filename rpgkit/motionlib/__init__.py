"""Robot motions: the rpgkit ``.npz`` schema, importers/exporters, ``MotionLib`` and RPG schedulers."""

from rpgkit.motionlib.schema import SCHEMA_VERSION, RobotMotion, load_motion, reorder_joints

__all__ = ["SCHEMA_VERSION", "RobotMotion", "load_motion", "reorder_joints"]
