"""Slow end-to-end runs: all of taiji.mp4 -> human clip -> G1 motion; a rendered mannequin with known truth."""

from __future__ import annotations

import os

import numpy as np
import pytest

from rpgkit.human import load_human_clip, smpl
from rpgkit.video import FitConfig, FrameRange, build_report, video_to_clip
from rpgkit.video.grounding import sole_heights


@pytest.mark.slow
def test_taiji_to_g1_motion(rpgkit_data, tmp_path):
    run = video_to_clip(rpgkit_data / "video" / "taiji.mp4")
    fit = run.fit
    rep = build_report(fit, run.wall_s, run.pose_s)
    assert rep["frames"] == 412 and rep["detected_frac"] == 1.0  # every frame detected
    assert rep["foot_ground_err_mm"] < 15.0 and rep["contact_frac"] > 0.5  # feet on the ground
    assert rep["reprojection_px_mean"] < 25.0
    soles = sole_heights(fit.clip.joints, fit.offsets).min(axis=1)
    assert np.percentile(np.abs(soles), 90) < 0.05  # the lower foot is at the floor nearly always
    path = fit.clip.save(tmp_path / "taiji.npz")

    from rpgkit.retarget import retarget_clip

    res = retarget_clip(load_human_clip(path))
    motion = res.motion
    assert motion.num_frames == 412 and motion.robot == "g1_23dof"
    assert res.report["pos_err_mean_mm"] < 60.0
    assert res.report["joint_limit_violations"] == 0
    feet = [motion.body_names.index(n) for n in ("left_ankle_roll_link", "right_ankle_roll_link")]
    foot_z = motion.body_pos_w[:, feet, 2].min(axis=1)
    assert np.percentile(foot_z, 90) < 0.12  # the robot stands on the floor too


@pytest.mark.slow
def test_rendered_mannequin_is_recovered(rpgkit_data, tmp_path):
    """MediaPipe on a MuJoCo-rendered figure playing real motion: joint error against the truth."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from rpgkit.video.synthetic import aligned_joint_error, render_mannequin_video

    z = np.load(rpgkit_data / "asap" / "smpl" / "video_kick_level1_filter_amass.npz")
    off = smpl.builtin_offsets(1.7)
    truth = smpl.smpl_fk(z["poses"], z["trans"], off)[:45]
    truth = truth - [0.0, 0.0, sole_heights(truth, off).min()]
    cam = render_mannequin_video(truth, 30.0, tmp_path / "kick.mp4", size=(960, 540))
    fit = video_to_clip(tmp_path / "kick.mp4", FrameRange(), FitConfig(height_m=1.7, focal_px=cam.focal_px)).fit
    assert fit.track.detected.mean() > 0.95
    err = aligned_joint_error(fit.clip.joints, truth)
    assert err.mean() < 0.12  # metres; typical monocular error is 5-10 cm
