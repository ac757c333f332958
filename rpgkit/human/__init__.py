"""Human motion in: the SMPL 24-joint skeleton, body models, readers, and the human clip ``.npz``."""

from rpgkit.human import smpl
from rpgkit.human.amass import clip_from_smpl, read_amass, read_gvhmr
from rpgkit.human.body_model import BodyModel, load_body_model
from rpgkit.human.bvh import PRESETS as BVH_PRESETS
from rpgkit.human.bvh import read_bvh
from rpgkit.human.clip import SCHEMA_VERSION, HumanClip, load_human_clip
from rpgkit.human.io import FORMATS, read_human_motion
from rpgkit.human.smpl import JOINT_NAMES as SMPL_JOINT_NAMES
from rpgkit.human.smpl import PARENTS as SMPL_PARENTS
from rpgkit.human.smpl import builtin_offsets, smpl_fk

__all__ = [
    "BVH_PRESETS", "FORMATS", "SCHEMA_VERSION", "SMPL_JOINT_NAMES", "SMPL_PARENTS", "BodyModel", "HumanClip",
    "builtin_offsets", "clip_from_smpl", "load_body_model", "load_human_clip", "read_amass", "read_bvh",
    "read_gvhmr", "read_human_motion", "smpl", "smpl_fk",
]
