"""Quality figures of a video fit, as the ``--report`` JSON of ``rpgkit video``."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from rpgkit.atomic import write_text_atomic
from rpgkit.video.fit import VideoFit, bone_length_cv
from rpgkit.video.grounding import FEET, sole_heights
from rpgkit.video.landmarks import DIRECT_JOINTS, LANDMARK_SUPPORT
from rpgkit.video.temporal import finite_difference


def reprojection_errors(fit: VideoFit, min_visibility: float = 0.5) -> np.ndarray:
    """Pixel distance (N,) between fitted joints projected into the image and the detected landmarks,
    for the 12 joints MediaPipe sees directly (hips, knees, ankles, shoulders, elbows, wrists)."""
    tr = fit.track
    px = fit.camera.project(fit.grounding.to_camera(fit.clip.joints))
    ks = list(DIRECT_JOINTS)
    ls = [DIRECT_JOINTS[k] for k in ks]
    err = np.linalg.norm(px[:, ks] - tr.image_xy[:, ls], axis=-1)
    ok = tr.detected[:, None] & (tr.visibility[:, ls] >= min_visibility)
    return err[ok]


def foot_metrics(fit: VideoFit) -> dict[str, float]:
    """Sole height error on contact frames and horizontal slide of contacting feet."""
    joints, c = fit.clip.joints, fit.contacts.contact
    soles = sole_heights(joints, fit.offsets)
    feet_xy = np.stack([0.5 * (joints[:, a, :2] + joints[:, f, :2]) for a, f in FEET], axis=1)
    slide = np.linalg.norm(np.diff(feet_xy, axis=0), axis=-1)  # (T-1, 2) m per frame
    both = c[1:] & c[:-1]
    return {
        "foot_ground_err_mm": float(np.mean(np.abs(soles[c])) * 1e3) if c.any() else float("nan"),
        "foot_ground_err_before_pinning_mm": float(np.mean(np.abs(fit.contacts.raw_sole_z[c])) * 1e3)
        if c.any() else float("nan"),
        "foot_skate_mm_per_frame": float(np.mean(slide[both]) * 1e3) if both.any() else float("nan"),
        "contact_frac": float(c.any(axis=1).mean()),
    }


def build_report(fit: VideoFit, wall_s: float, pose_s: float | None = None, landmarks_reused: bool = False) -> dict:
    """All figures; ``wall_s`` is the whole run (decode, pose, fit), ``pose_s`` the pose model alone.
    With ``landmarks_reused`` (a landmark cache was read) ``fps_processed`` covers the fitting only."""
    clip, tr = fit.clip, fit.track
    acc = np.linalg.norm(finite_difference(clip.joints, clip.fps, order=2), axis=-1)
    reproj = reprojection_errors(fit)
    seen = tr.visibility >= 0.5
    raw_valid = np.all(np.where(LANDMARK_SUPPORT[None], seen[:, None, :], True), axis=-1) & tr.detected[:, None]
    report = {
        "frames": int(clip.num_frames),
        "detected_frac": float(tr.detected.mean()),
        "bone_length_cv": bone_length_cv(clip.joints),
        "landmark_bone_length_cv": bone_length_cv(fit.landmark_joints, raw_valid),
        "jitter": float(acc.mean()),
        **foot_metrics(fit),
        "fps_processed": float(clip.num_frames / wall_s) if wall_s > 0 else float("nan"),
        "reprojection_px_mean": float(reproj.mean()) if reproj.size else float("nan"),
        "reprojection_px_median": float(np.median(reproj)) if reproj.size else float("nan"),
        "ik_residual_mm": float(np.mean(fit.ik.residual_m) * 1e3),
        "stature_m": float(_stature(fit.offsets)),
        "root_travel_m": float(np.linalg.norm(np.ptp(clip.joints[:, 0, :2], axis=0))),
        "root_height_range_m": [float(clip.joints[:, 0, 2].min()), float(clip.joints[:, 0, 2].max())],
        "gravity_from": fit.grounding.up_source,
        "focal_px": float(fit.camera.focal_px),
        "fps": float(clip.fps),
        "image_size": list(tr.image_size),
        "backend": tr.backend,
        "landmarks_reused": bool(landmarks_reused),
    }
    if pose_s is not None and pose_s > 0:
        report["fps_pose_model"] = float(clip.num_frames / pose_s)
    return report


def _stature(offsets: np.ndarray) -> float:
    from rpgkit.human.smpl import stature

    return stature(offsets)


def write_report(report: dict, path: str | os.PathLike) -> Path:
    """Write the report as JSON, atomically."""
    return write_text_atomic(path, json.dumps(report, indent=2) + "\n")
