"""The real pose model on rendered mannequins: one person followed while another crosses in front, a turn
whose mirror flips are repaired, and crop landmarks that land where whole-frame ones do (taiji.mp4)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.human import smpl
from rpgkit.video import FitConfig, FrameRange, build_report, video_to_clip
from rpgkit.video.grounding import sole_heights
from rpgkit.video.pose import LM
from rpgkit.video.subject import SubjectSpec

SIZE = (640, 360)
FPS = 30.0


def _asap(data, name, frames):
    z = np.load(data / "asap" / "smpl" / f"video_{name}_filter_amass.npz")
    off = smpl.builtin_offsets(1.7)
    j = smpl.smpl_fk(z["poses"], z["trans"], off)[:frames]
    return j - [0.0, 0.0, sole_heights(j, off).min()]


@pytest.fixture(scope="module")
def crossing(rpgkit_data, tmp_path_factory):
    """A kicking mannequin (blue) and a taller walker (red) who crosses in front of it, 1.6 m nearer."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from rpgkit.video.synthetic import PASSER_PALETTE, MannequinView, render_mannequin_video, walking_joints

    a = _asap(rpgkit_data, "kick_level1", 90)
    view = MannequinView.facing(a, SIZE, distance=3.8)
    toward = -view.camera_from_world[2]
    toward[2] = 0.0
    toward /= np.linalg.norm(toward)
    side = np.cross([0.0, 0.0, 1.0], toward)
    c = np.array([view.lookat[0], view.lookat[1], 0.0]) + 1.6 * toward
    b = walking_joints(len(a), FPS, (c - 1.5 * side)[:2], (c + 2.2 * side)[:2], height=1.8)
    path = tmp_path_factory.mktemp("crossing") / "crossing.mp4"
    render_mannequin_video(a, FPS, path, size=SIZE, distance=3.8, others=[(b, PASSER_PALETTE)])
    return path, a, b, view


def _nearest(track, view, a, b):
    """Per detected frame: 'A' or 'B', whichever mannequin's projected pelvis the hip landmarks are at."""
    hip = 0.5 * (track.image_xy[:, LM["left_hip"]] + track.image_xy[:, LM["right_hip"]])
    da = np.linalg.norm(hip - view.project(a[:, 0]), axis=1)
    db = np.linalg.norm(hip - view.project(b[:, 0]), axis=1)
    return np.where(~track.detected, ".", np.where(da < db, "A", "B")), da


@pytest.mark.slow
def test_the_chosen_person_is_followed_while_another_crosses_in_front(crossing):
    from rpgkit.video.synthetic import aligned_joint_error

    path, a, b, view = crossing
    px_a, px_b = view.project(a[:, 0]), view.project(b[:, 0])
    assert (np.abs(px_a[:, 0] - px_b[:, 0]) < 40).sum() >= 8  # the walker really passes in front

    run = video_to_clip(path, FrameRange(), FitConfig(height_m=1.7), subject=SubjectSpec("auto"))
    fit = run.fit
    who, da = _nearest(fit.track, view, a, b)
    assert "B" not in who  # never the passer-by
    assert fit.track.detected.mean() > 0.75 and np.median(da[fit.track.detected]) < 12.0  # pixels
    rep = build_report(fit, run.wall_s, run.pose_s, tracking=run.tracking)
    assert rep["subject_switches"] == 0 and rep["max_root_speed"] < 3.0 and rep["trustworthy"]
    assert rep["tracker_rejections"] >= 1  # it did see the other one, and refused it
    err = aligned_joint_error(fit.clip.joints, a)
    assert err[:, 0].max() < 0.35 and err[:, 0].mean() < 0.15  # root track vs the chosen one's truth [m]
    box = fit.track.subject_box[fit.track.detected]
    centre = box[:, :2] + 0.5 * box[:, 2:]
    assert np.median(np.linalg.norm(centre - px_a[fit.track.detected], axis=1)) < 0.25 * np.median(box[:, 3])

    # the pose model alone, on whole frames, goes over to the walker; the fitter cuts those frames out
    plain = video_to_clip(path, FrameRange(), FitConfig(height_m=1.7), subject=None).fit
    who_plain, _ = _nearest(plain.track, view, a, b)
    assert (who_plain == "B").sum() >= 10
    assert plain.identity.switches >= 1
    assert not plain.identity.kept[who_plain == "B"].any()
    err_plain = aligned_joint_error(plain.clip.joints, a)
    assert err_plain[:, 0].max() < 0.35


@pytest.mark.slow
def test_cli_follows_a_box_and_strict_refuses_an_untrustworthy_clip(crossing, tmp_path):
    path, a, b, view = crossing
    runner = CliRunner()
    pa = view.project(a[0])
    x0, y0 = pa.min(axis=0) - 15
    x1, y1 = pa.max(axis=0) + 15
    rep = tmp_path / "r.json"
    res = runner.invoke(app, ["video", str(path), "-o", str(tmp_path / "a.npz"), "--report", str(rep),
                              "--subject", f"{x0:.0f},{y0:.0f},{x1 - x0:.0f},{y1 - y0:.0f}", "--end", "60"])
    assert res.exit_code == 0, res.output
    r = json.loads(rep.read_text())
    assert r["subject"].count(",") == 3 and r["subject_switches"] == 0 and r["people_in_first_frame"] >= 1
    # whole frames: the switch to the walker is found, warned about, and --strict refuses to write
    out = tmp_path / "plain.npz"
    res = runner.invoke(app, ["video", str(path), "-o", str(out), "--subject", "none", "--strict",
                              "--report", str(rep)])
    text = " ".join(res.output.split())
    assert res.exit_code == 2 and "not trustworthy" in text and "switch" in text and not out.exists()
    assert json.loads(rep.read_text())["subject_switches"] >= 1
    res = runner.invoke(app, ["video", str(path), "-o", str(out), "--subject", "none"])
    assert res.exit_code == 0 and "warning" in res.output and out.exists()


@pytest.mark.slow
def test_a_turn_away_is_repaired(rpgkit_data, tmp_path):
    """ASAP's CR7 jump turns the body by ~190 degrees: MediaPipe reports the mirror image afterwards."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from rpgkit.video.synthetic import aligned_joint_error, render_mannequin_video

    truth = _asap(rpgkit_data, "CR7_level1", 90)
    cam = render_mannequin_video(truth, FPS, tmp_path / "cr7.mp4", size=SIZE, distance=3.8)
    lm = tmp_path / "lm.npz"
    cfg = FitConfig(height_m=1.7, focal_px=cam.focal_px)
    fit = video_to_clip(tmp_path / "cr7.mp4", FrameRange(), cfg, landmarks_path=lm).fit
    plain = video_to_clip(tmp_path / "cr7.mp4", FrameRange(),
                          FitConfig(height_m=1.7, focal_px=cam.focal_px, repair_flips=False), landmarks_path=lm).fit
    assert fit.flipped[70:].all() and not fit.flipped[:40].any()  # after the turn, and only then
    err, err_plain = (aligned_joint_error(f.clip.joints, truth)[60:].mean() for f in (fit, plain))
    assert err < 0.7 * err_plain and err < 0.2  # metres, the frames after the turn


@pytest.mark.slow
def test_crop_landmarks_land_where_whole_frame_ones_do(rpgkit_data):
    video = rpgkit_data / "video" / "taiji.mp4"
    crop = video_to_clip(video, FrameRange(0, 60), subject=SubjectSpec("auto"))
    whole = video_to_clip(video, FrameRange(0, 60), subject=None)
    a, b = crop.fit.track, whole.fit.track
    assert a.detected.all() and b.detected.all()
    body = [LM[n] for n in ("left_shoulder", "right_shoulder", "left_hip", "right_hip", "left_knee", "right_knee",
                            "left_ankle", "right_ankle")]
    gap = np.linalg.norm(a.image_xy[:, body] - b.image_xy[:, body], axis=-1)
    assert np.median(gap) < 5.0 and np.percentile(gap, 90) < 12.0  # pixels, in a 1280 x 720 frame
    root_gap = np.linalg.norm(crop.fit.clip.joints[:, 0] - whole.fit.clip.joints[:, 0], axis=-1)
    assert np.median(root_gap) < 0.05
