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


def reprojection_errors(fit: VideoFit, min_visibility: float = 0.5, kept: np.ndarray | None = None) -> np.ndarray:
    """Pixel distance (N,) between fitted joints projected into the image and the detected landmarks,
    for the 12 joints MediaPipe sees directly (hips, knees, ankles, shoulders, elbows, wrists), on the
    ``kept`` frames (default: all detected)."""
    tr = fit.track
    px = fit.camera.project(fit.grounding.to_camera(fit.clip.joints))
    ks = list(DIRECT_JOINTS)
    ls = [DIRECT_JOINTS[k] for k in ks]
    err = np.linalg.norm(px[:, ks] - tr.image_xy[:, ls], axis=-1)
    use = tr.detected if kept is None else tr.detected & kept
    ok = use[:, None] & (tr.visibility[:, ls] >= min_visibility)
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


# A clip is not trustworthy when any of these holds (one-line warning; exit 2 with --strict).
MAX_ROOT_SPEED = 6.0  # m/s of the output's pelvis
MAX_LOST_FRAC = 0.2  # of the frames not fitted (undetected or rejected)
MAX_LOST_RUN_S = 1.0  # longest stretch of lost frames


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def trust_figures(fit: VideoFit) -> dict:
    """Does the clip follow one person, moving as a body can? Figures and the reasons it may not."""
    clip = fit.clip
    lost = fit.identity.lost
    runs = _runs(lost)
    longest = max(runs, key=lambda r: r[1] - r[0]) if runs else (0, 0)
    speed = np.linalg.norm(finite_difference(clip.joints[:, 0], clip.fps), axis=-1)
    raw = fit.raw_root
    ok = np.isfinite(raw).all(axis=1)
    raw_speed = np.linalg.norm(np.diff(raw[ok], axis=0), axis=1) * clip.fps / np.maximum(np.diff(np.flatnonzero(ok)), 1)
    fig = {
        "subject_switches": int(fit.identity.switches),
        "implausible_frames": int(fit.identity.implausible),
        "lost_frames": int(lost.sum()),
        "lost_runs": len(runs),
        "longest_lost_s": float((longest[1] - longest[0]) / clip.fps),
        "kept_segments": [list(s) for s in fit.identity.segments],
        "max_root_speed": float(speed.max()),
        "max_root_speed_raw": float(raw_speed.max()) if raw_speed.size else float("nan"),
        "min_root_z": float(clip.joints[:, 0, 2].min()),
        "flipped_frames": int(fit.flipped.sum()),
    }
    why = []
    if fig["subject_switches"]:
        why.append(f"{fig['subject_switches']} switch(es) to another person removed")
    if lost.mean() > MAX_LOST_FRAC:
        why.append(f"{fig['lost_frames']} of {clip.num_frames} frames lost")
    if fig["longest_lost_s"] > MAX_LOST_RUN_S:
        why.append(f"lost for {fig['longest_lost_s']:.1f} s at frames {longest[0]}-{longest[1] - 1}")
    if fig["max_root_speed"] > MAX_ROOT_SPEED:
        why.append(f"root speed {fig['max_root_speed']:.1f} m/s")
    if fig["min_root_z"] < 0.0:
        why.append(f"root below the floor (z = {fig['min_root_z']:.2f} m)")
    fig["trustworthy"] = not why
    fig["untrustworthy_because"] = why
    return fig


def build_report(fit: VideoFit, wall_s: float, pose_s: float | None = None, landmarks_reused: bool = False,
                 tracking=None) -> dict:
    """All figures; ``wall_s`` is the whole run (decode, pose, fit), ``pose_s`` the pose model alone.
    With ``landmarks_reused`` (a landmark cache was read) ``fps_processed`` covers the fitting only.
    ``tracking`` (:class:`rpgkit.video.pipeline.Tracking`) adds the subject choice and tracker counts."""
    clip, tr = fit.clip, fit.track
    acc = np.linalg.norm(finite_difference(clip.joints, clip.fps, order=2), axis=-1)
    reproj = reprojection_errors(fit, kept=fit.identity.kept)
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
    report.update(trust_figures(fit))
    report["subject"] = tr.subject or "whole frames"
    if tracking is not None:
        report["tracker_rejections"] = int(tracking.log.rejections)
        report["tracker_reacquisitions"] = int(tracking.log.reacquisitions)
        sel = tracking.selection
        if sel is not None:
            report["subject_first_frame"] = int(sel.frame_index)
            report["people_in_first_frame"] = int(sel.people)
    if pose_s is not None and pose_s > 0:
        report["fps_pose_model"] = float(clip.num_frames / pose_s)
    return report


def _stature(offsets: np.ndarray) -> float:
    from rpgkit.human.smpl import stature

    return stature(offsets)


def write_report(report: dict, path: str | os.PathLike) -> Path:
    """Write the report as JSON, atomically."""
    return write_text_atomic(path, json.dumps(report, indent=2) + "\n")
