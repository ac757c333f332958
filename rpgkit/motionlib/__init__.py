"""Robot motions: the rpgkit ``.npz`` schema, importers/exporters, ``MotionLib`` and RPG schedulers."""

from rpgkit.motionlib.io import FORMATS, export_motion, import_motion, import_motions
from rpgkit.motionlib.motion_lib import MotionLib, MotionState
from rpgkit.motionlib.schedulers import time_jump, transition
from rpgkit.motionlib.schema import SCHEMA_VERSION, RobotMotion, load_motion, reorder_joints

__all__ = [
    "FORMATS",
    "SCHEMA_VERSION",
    "MotionLib",
    "MotionState",
    "RobotMotion",
    "export_motion",
    "import_motion",
    "import_motions",
    "load_motion",
    "reorder_joints",
    "time_jump",
    "transition",
]
