"""Recovered joint error of ``rpgkit video`` against ground truth, through the real pose model.

The four ASAP SMPL clips (real human motion: kick, jump forward, side jump, CR7 jump-and-turn) are
played by a capsule mannequin rendered with MuJoCo (``rpgkit.video.synthetic``), which MediaPipe does
detect; the video then goes through the whole pipeline (decode, subject tracking, MediaPipe on the crop,
fit) and the fitted joints are compared with the clip's joints after one heading rotation + translation
for the whole clip (a monocular fit fixes those by convention). Reported per clip, with the true focal
length (``--focal``), with rpgkit's default guess (the image diagonal), and "before": the pipeline
before issue 18 (whole frames, no identity check, no mirror-flip repair) with the true focal, in mm:

* ``mpjpe_mm``: mean joint error, root trajectory included; ``root_mm``: pelvis trajectory error;
* ``pa_mpjpe_mm``: per-frame Procrustes-aligned (pose only) error, for comparison with the literature;
* ``root_height_range`` true vs fitted (does a jump go up?); ``flipped_frames``: mirror flips repaired.

Writes benchmarks/results/video_accuracy.json (a run on some clips updates their entries only).
Needs MUJOCO_GL=egl; slow (rendering on the CPU).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
CLIPS = ("kick_level1", "jump_forward_level1", "side_jump_level1", "CR7_level1")


def pa_mpjpe(pred: np.ndarray, truth: np.ndarray) -> float:
    """Mean per-frame error after a similarity (rotation, scale, translation) alignment per frame."""
    errs = []
    for p, g in zip(pred, truth, strict=True):
        p0, g0 = p - p.mean(0), g - g.mean(0)
        U, S, Vt = np.linalg.svd(p0.T @ g0)
        d = np.sign(np.linalg.det(Vt.T @ U.T))
        D = np.diag([1.0, 1.0, d])
        R = Vt.T @ D @ U.T
        s = np.trace(np.diag(S) @ D) / np.sum(p0**2)
        errs.append(np.linalg.norm(s * p0 @ R.T - g0, axis=1).mean())
    return float(np.mean(errs))


def main(frames: int | None = None, clips: tuple[str, ...] = CLIPS) -> dict:
    from rpgkit.human import smpl
    from rpgkit.video import FitConfig, FrameRange, video_to_clip
    from rpgkit.video.grounding import sole_heights
    from rpgkit.video.subject import SubjectSpec
    from rpgkit.video.synthetic import aligned_joint_error, render_mannequin_video

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in clips:
            z = np.load(DATA / "asap" / "smpl" / f"video_{name}_filter_amass.npz")
            off = smpl.builtin_offsets(1.7)
            joints = smpl.smpl_fk(z["poses"], z["trans"], off)[:frames]
            joints = joints - [0.0, 0.0, sole_heights(joints, off).min()]
            video = Path(tmp) / f"{name}.mp4"
            cam = render_mannequin_video(joints, 30.0, video)
            row = {"frames": len(joints)}
            before = {"repair_flips": False, "max_root_speed": np.inf, "max_stature_change": np.inf}
            for label, focal, extra, subject in (("true_focal", cam.focal_px, {}, SubjectSpec()),
                                                 ("default_focal", None, {}, SubjectSpec()),
                                                 ("before", cam.focal_px, before, None)):
                run = video_to_clip(video, FrameRange(), FitConfig(height_m=1.7, focal_px=focal, **extra),
                                    landmarks_path=Path(tmp) / f"{name}_{subject is None}_lm.npz", subject=subject)
                fit = run.fit
                err = aligned_joint_error(fit.clip.joints, joints)
                row[label] = {
                    "detected_frac": float(fit.track.detected.mean()),
                    "mpjpe_mm": float(err.mean() * 1e3), "root_mm": float(err[:, 0].mean() * 1e3),
                    "pa_mpjpe_mm": pa_mpjpe(fit.clip.joints, joints) * 1e3,
                    "root_height_range_true": [float(joints[:, 0, 2].min()), float(joints[:, 0, 2].max())],
                    "root_height_range_fit": [float(fit.clip.joints[:, 0, 2].min()),
                                              float(fit.clip.joints[:, 0, 2].max())],
                    "focal_px": float(fit.camera.focal_px),
                    "flipped_frames": int(fit.flipped.sum()),
                }
            out[name] = row
            t, d, b = row["true_focal"], row["default_focal"], row["before"]
            print(f"{name:22s} detected {100 * t['detected_frac']:5.1f}%  MPJPE {t['mpjpe_mm']:5.0f} mm "
                  f"(before {b['mpjpe_mm']:4.0f}, flips repaired {t['flipped_frames']}) "
                  f"(root {t['root_mm']:4.0f}, PA {t['pa_mpjpe_mm']:4.0f})  default focal: MPJPE "
                  f"{d['mpjpe_mm']:5.0f} mm  root z true {t['root_height_range_true'][0]:.2f}-"
                  f"{t['root_height_range_true'][1]:.2f} fit {t['root_height_range_fit'][0]:.2f}-"
                  f"{t['root_height_range_fit'][1]:.2f}", flush=True)
    res = REPO / "benchmarks" / "results" / "video_accuracy.json"
    res.parent.mkdir(parents=True, exist_ok=True)
    old = json.loads(res.read_text()) if res.is_file() and clips != CLIPS else {}
    res.write_text(json.dumps({**old, **out}, indent=2) + "\n")
    return out


if __name__ == "__main__":
    # python benchmarks/video_accuracy.py [frames|all] [clip ...]
    n = sys.argv[1] if len(sys.argv) > 1 else "all"
    main(None if n == "all" else int(n), tuple(sys.argv[2:]) or CLIPS)
