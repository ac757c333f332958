"""Human motion -> Unitree G1: correspondence and scaling, contact-aware IK, quality report, batches."""

from rpgkit.retarget.config import RetargetConfig
from rpgkit.retarget.metrics import REPORT_KEYS, quality_report
from rpgkit.retarget.pipeline import RetargetResult, retarget_clip, skill_from_path

__all__ = ["REPORT_KEYS", "RetargetConfig", "RetargetResult", "quality_report", "retarget_clip", "skill_from_path"]
