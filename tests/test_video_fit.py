"""The fitting stage end to end on landmark tracks with known ground truth (real ASAP SMPL motion)."""

from __future__ import annotations

import numpy as np
import pytest

from rpgkit.human import HumanClip, load_human_clip, smpl
from rpgkit.video import FitConfig, VideoError, fit_track, load_landmarks, save_landmarks
from rpgkit.video.camera import PinholeCamera
from rpgkit.video.fit import bone_length_cv
from rpgkit.video.grounding import sole_heights
from rpgkit.video.report import build_report
from rpgkit.video.synthetic import aligned_joint_error, camera_looking_at, synthetic_track


def _scene(rpgkit_data, name, noise_px=0.0, noise_m=0.0, azimuth=20.0):
    z = np.load(rpgkit_data / "asap" / "smpl" / f"video_{name}_filter_amass.npz")
    off = smpl.builtin_offsets(1.7)
    joints = smpl.smpl_fk(z["poses"], z["trans"], off)
    joints = joints - [0.0, 0.0, sole_heights(joints, off).min()]
    cam = PinholeCamera.default_for(1280, 720)
    R, eye = camera_looking_at(np.median(joints[:, 0], axis=0), 4.5, 1.3, azimuth)
    return joints, synthetic_track(joints, 30.0, cam, R, eye, (1280, 720), noise_px, noise_m)


@pytest.mark.parametrize("name,mpjpe_mm", [("kick_level1", 35.0), ("CR7_level1", 40.0)])
def test_recovers_known_motion_in_millimetres(rpgkit_data, name, mpjpe_mm):
    truth, track = _scene(rpgkit_data, name)
    fit = fit_track(track, FitConfig(height_m=1.7))
    err = aligned_joint_error(fit.clip.joints, truth)
    assert err.mean() * 1e3 < mpjpe_mm
    assert err[:, 0].mean() * 1e3 < 30.0  # the root trajectory from the image
    rep = build_report(fit, wall_s=1.0)
    assert rep["reprojection_px_mean"] < 6.0
    assert rep["bone_length_cv"] < 1e-9 and rep["detected_frac"] == 1.0


def test_a_jump_goes_up_and_lands(rpgkit_data):
    truth, track = _scene(rpgkit_data, "CR7_level1")
    fit = fit_track(track, FitConfig(height_m=1.7))
    z_fit, z_true = fit.clip.joints[:, 0, 2], truth[:, 0, 2]
    assert np.ptp(z_true) > 0.45
    assert abs(np.ptp(z_fit) - np.ptp(z_true)) < 0.1
    assert np.corrcoef(z_fit, z_true)[0, 1] > 0.95
    soles = sole_heights(fit.clip.joints, fit.offsets)
    assert np.abs(soles[fit.contacts.contact]).mean() < 0.02


@pytest.mark.parametrize("azimuth", [0.0, 90.0])  # the jump goes along the camera axis / across the image
def test_a_side_jump_moves_the_root(rpgkit_data, azimuth):
    truth, track = _scene(rpgkit_data, "side_jump_level1", azimuth=azimuth)
    fit = fit_track(track, FitConfig(height_m=1.7))
    travel_true = np.linalg.norm(truth[-1, 0, :2] - truth[0, 0, :2])
    travel_fit = np.linalg.norm(fit.clip.joints[-1, 0, :2] - fit.clip.joints[0, 0, :2])
    assert travel_true > 0.4
    assert travel_fit == pytest.approx(travel_true, rel=0.15)


def test_noise_is_smoothed_and_gaps_are_filled(rpgkit_data):
    truth, clean = _scene(rpgkit_data, "kick_level1")
    _, noisy = _scene(rpgkit_data, "kick_level1", noise_px=2.0, noise_m=0.015)
    det = noisy.detected.copy()
    det[40:46] = False  # six frames with nobody found
    vis = noisy.visibility.copy()
    vis[:, 15] = 0.1  # left wrist never confidently seen
    from dataclasses import replace

    noisy = replace(noisy, detected=det, visibility=vis,
                    world_xyz=np.where(det[:, None, None], noisy.world_xyz, np.nan))
    fit = fit_track(noisy, FitConfig(height_m=1.7))
    assert np.isfinite(fit.clip.joints).all()
    err = aligned_joint_error(fit.clip.joints, truth)
    assert err.mean() < 0.05
    rep = build_report(fit, 1.0)
    raw_jitter = np.linalg.norm(np.diff(noisy.world_xyz[~np.isnan(noisy.world_xyz).any(axis=(1, 2))], 2, axis=0),
                                axis=-1).mean() * 30.0**2
    assert rep["jitter"] < 0.5 * raw_jitter
    assert fit.clip.confidence[40:46].max() == 0.0
    assert rep["detected_frac"] == pytest.approx(1 - 6 / len(det))


def test_clip_round_trips_and_matches_smpl_fk(rpgkit_data, tmp_path):
    truth, track = _scene(rpgkit_data, "kick_level1")
    fit = fit_track(track, FitConfig())
    path = fit.clip.save(tmp_path / "clip.npz")
    clip = load_human_clip(path)
    assert isinstance(clip, HumanClip) and clip.joint_names == smpl.JOINT_NAMES
    assert clip.poses.shape == (len(truth), 72) and clip.confidence.shape == (len(truth), 24)
    np.testing.assert_allclose(smpl.smpl_fk(clip.poses, clip.trans, fit.offsets), clip.joints, atol=1e-6)
    assert bone_length_cv(clip.joints) < 1e-9
    assert "rpgkit video" in clip.source


def test_landmark_files_round_trip(rpgkit_data, tmp_path):
    _, track = _scene(rpgkit_data, "kick_level1")
    back = load_landmarks(save_landmarks(track, tmp_path / "lm.npz"))
    np.testing.assert_array_equal(back.image_xy, track.image_xy)
    assert back.image_size == (1280, 720) and back.fps == 30.0


def test_nobody_found_is_a_clear_error(rpgkit_data):
    _, track = _scene(rpgkit_data, "kick_level1")
    from dataclasses import replace

    empty = replace(track, detected=np.zeros_like(track.detected))
    with pytest.raises(VideoError, match="no person found in any of the 119 frames"):
        fit_track(empty, source="empty.mp4")


def _rotation_rate_p99(poses: np.ndarray, fps: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    p = poses.reshape(len(poses), 24, 3)
    out = []
    for j in range(24):
        r = Rotation.from_rotvec(p[:, j])
        out.append(np.percentile((r[1:] * r[:-1].inv()).magnitude() * fps, 99))
    return np.array(out)


@pytest.mark.parametrize("name", ["kick_level1", "CR7_level1"])
def test_rotations_do_not_flip_on_noisy_landmarks(rpgkit_data, name):
    """Twist about a bone is invisible in positions; the fit must not let it spin or flip by 180 deg."""
    z = np.load(rpgkit_data / "asap" / "smpl" / f"video_{name}_filter_amass.npz")
    _, track = _scene(rpgkit_data, name, noise_px=2.0, noise_m=0.015)
    fit = fit_track(track, FitConfig(height_m=1.7))
    got = _rotation_rate_p99(fit.clip.poses, 30.0)
    truth = _rotation_rate_p99(z["poses"], 30.0)
    assert got.max() < 2.5 * truth.max() + 5.0, dict(zip(smpl.JOINT_NAMES, got.round(1), strict=True))


@pytest.mark.parametrize("case", ["leading_gap", "one_detection", "three_frames", "low_fps"])
def test_awkward_tracks_still_give_a_valid_clip(rpgkit_data, case):
    from dataclasses import replace

    _, track = _scene(rpgkit_data, "kick_level1")
    det = track.detected.copy()
    if case == "leading_gap":
        det[:15] = False
    elif case == "one_detection":
        det[:] = False
        det[50] = True
    elif case == "three_frames":
        track = replace(track, image_xy=track.image_xy[:3], world_xyz=track.world_xyz[:3],
                        visibility=track.visibility[:3], detected=det[:3], frame_index=track.frame_index[:3])
        det = det[:3]
    elif case == "low_fps":
        track = replace(track, fps=2.0)
    track = replace(track, detected=det, world_xyz=np.where(det[:, None, None], track.world_xyz, np.nan))
    fit = fit_track(track, FitConfig())
    clip = fit.clip.validate()
    assert np.isfinite(clip.joints).all() and clip.num_frames == len(det)
    assert (clip.confidence[~det] == 0).all()
