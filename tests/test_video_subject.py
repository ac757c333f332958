"""Subject choice, the crop mapping, the identity/plausibility check and mirror-flip repair (no pose model)."""

from __future__ import annotations

import numpy as np
import pytest

from rpgkit.errors import RpgkitError
from rpgkit.human import smpl
from rpgkit.video import FitConfig, fit_track
from rpgkit.video.camera import PinholeCamera
from rpgkit.video.orientation import (
    MIRROR_LANDMARKS,
    FlipConfig,
    body_up,
    detect_flips,
    facing_yaw,
    flip_search,
    mirror_frames,
)
from rpgkit.video.plausibility import check_identity
from rpgkit.video.pose import LM, Landmarks33
from rpgkit.video.subject import Box, Person, SubjectSpec, choose, presence_in
from rpgkit.video.synthetic import aligned_joint_error, camera_looking_at, synthetic_track
from rpgkit.video.tracker import crop_square


def test_subject_spec_parses_every_form_and_names_the_option_when_wrong():
    assert SubjectSpec.parse("auto").mode == "auto" and SubjectSpec.parse("Centre").mode == "center"
    b = SubjectSpec.parse("10,20,300,400")
    assert b.mode == "box" and b.box == Box(10, 20, 300, 400) and str(b) == "10,20,300,400"
    assert SubjectSpec.parse("2").index == 2
    for bad in ("0", "-1", "1,2,3", "1,2,0,4", "tallest"):
        with pytest.raises(RpgkitError, match="--subject"):
            SubjectSpec.parse(bad)


def _person(x, y, w, h, vis=0.9):
    lm = Landmarks33(np.tile([x + w / 2, y + h / 2], (33, 1)), np.zeros((33, 3)), np.full(33, vis))
    return Person(lm, Box(x, y, w, h), vis, None)


def test_choose_follows_each_rule():
    size = (1000, 500)
    left, mid, big = _person(50, 100, 80, 200), _person(450, 100, 90, 220), _person(700, 50, 200, 420)
    people = [mid, big, left]
    assert choose(people, SubjectSpec("largest"), size) is big
    assert choose(people, SubjectSpec("center"), size) is mid
    assert choose(people, SubjectSpec("index", index=1), size) is left
    assert choose(people, SubjectSpec("index", index=3), size) is big
    with pytest.raises(RpgkitError, match="only 3 people found"):
        choose(people, SubjectSpec("index", index=4), size)
    assert choose(people, SubjectSpec.parse("690,40,220,440"), size) is big
    assert choose(people, SubjectSpec.parse("0,480,10,10"), size) is None  # nobody there: track the box
    # auto: the central person wins while present; one who is gone after the first frame does not
    assert choose(people, SubjectSpec("auto"), size, presence=[1.0, 1.0, 1.0]) is mid
    assert choose(people, SubjectSpec("auto"), size, presence=[0.0, 1.0, 1.0]) is big
    assert presence_in([[big], [mid]], mid) == 0.5


def test_crop_square_maps_back_to_the_full_image():
    frame = np.zeros((720, 1280, 3), np.uint8)
    pts = np.array([[300.0, 200.0], [420.0, 610.0], [1270.0, 20.0]])
    for x, y in pts.astype(int):
        frame[y - 1:y + 2, x - 1:x + 2] = 255
    for centre, side in (((360, 400), 600.0), ((1200, 100), 300.0)):  # inside, and past the corner
        crop, s, corner = crop_square(frame, np.array(centre), side, 384)
        assert crop.shape == (384, 384, 3)
        for p in pts:
            u = (p - corner) * s
            if not (5 < u[0] < 379 and 5 < u[1] < 379):
                continue
            y, x = np.unravel_index(np.argmax(crop[..., 0].astype(float)[int(u[1]) - 6:int(u[1]) + 7,
                                                                         int(u[0]) - 6:int(u[0]) + 7]), (13, 13))
            found = np.array([int(u[0]) - 6 + x, int(u[1]) - 6 + y], float)
            np.testing.assert_allclose(found / s + corner, p, atol=2.0 / s + 1.0)


def _walk(T=150, fps=30.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(T) / fps
    root = np.stack([1.5 * t, 0.2 * np.sin(t), 4.0 + 0.02 * rng.standard_normal(T)], axis=1)
    root[:, :2] += 0.01 * rng.standard_normal((T, 2))
    return root, 1.3 + 0.01 * rng.standard_normal(T)


def test_identity_check_keeps_a_walking_person_and_cuts_out_someone_else():
    root, stature = _walk()
    det = np.ones(len(root), bool)
    ok = check_identity(root, stature, det, 30.0)
    assert ok.kept.all() and ok.switches == 0 and ok.implausible == 0
    # someone else, 2 m nearer the camera, for 40 frames; one frame jumping 1 m; a frame not detected
    other = root.copy()
    other[60:100] += [0.5, 0.0, -2.0]
    other[30] += [1.0, 0.0, 0.0]
    det[120] = False
    tall = stature.copy()
    tall[60:100] *= 1.15
    chk = check_identity(other, tall, det, 30.0)
    assert chk.rejected[60:100].all() and chk.rejected[30]
    assert chk.switches == 1 and chk.implausible == 1
    assert chk.kept.sum() == 150 - 40 - 1 - 1
    assert chk.segments[0][0] == 0 and chk.segments[-1][1] == 150
    # the same person seen again after the other one: kept (one chain); a stature step alone also cuts
    grown = stature.copy()
    grown[90:] *= 1.2
    assert check_identity(root, grown, np.ones(150, bool), 30.0).rejected[90:].all()


def _turning_joints(data, T=90):
    """The real ASAP kick clip turned about the vertical by 190 degrees between frames 30 and 60."""
    from scipy.spatial.transform import Rotation

    z = np.load(data / "asap" / "smpl" / "video_kick_level1_filter_amass.npz")
    j = smpl.smpl_fk(z["poses"], z["trans"], smpl.builtin_offsets(1.7))[:T]
    j = j - [0.0, 0.0, j[..., 2].min()]
    angle = np.deg2rad(190.0) * np.clip((np.arange(T) - 30) / 30.0, 0.0, 1.0)
    c = j[:, :1, :2].mean(axis=0)
    out = j.copy()
    for t in range(T):
        R = Rotation.from_euler("z", angle[t]).as_matrix()
        out[t, :, :2] = (j[t, :, :2] - c) @ R[:2, :2].T + c
    return out


def test_mirror_flips_after_a_turn_are_found_and_repaired(rpgkit_data):
    joints = _turning_joints(rpgkit_data)
    R, eye = camera_looking_at(joints[0, 0], 4.5, 1.2)
    pin = PinholeCamera.default_for(1280, 720, focal_px=1000.0)
    truth = synthetic_track(joints, 30.0, pin, R, eye, (1280, 720), noise_px=1.0, noise_m=0.01)
    yaw = facing_yaw(truth.world_xyz)
    away = np.cos(yaw) < -0.2
    assert away[70:].all() and not away[:30].any()  # the truth faces away after the turn
    # what a front-biased model reports: the mirror image once the body is past its profile
    wrong = np.zeros(truth.num_frames, bool)
    wrong[np.flatnonzero(np.cos(yaw) < -0.3)[0]:] = True
    reported = mirror_frames(truth, wrong)
    assert not (np.cos(facing_yaw(reported.world_xyz)) < -0.35).any()  # it always "faces the camera"
    found = detect_flips(reported, reported.detected)
    assert (found == wrong).mean() > 0.97
    repaired = mirror_frames(reported, found)
    ok = found == wrong
    np.testing.assert_allclose(repaired.image_xy[ok], truth.image_xy[ok])
    np.testing.assert_allclose(repaired.world_xyz[ok], truth.world_xyz[ok], atol=1e-9)
    # end to end through the fitter: the repair brings the error back to that of the true track
    cfg = FitConfig(height_m=1.7, focal_px=1000.0)
    err_truth = aligned_joint_error(fit_track(truth, cfg).clip.joints, joints).mean()
    err_plain = aligned_joint_error(fit_track(reported, FitConfig(height_m=1.7, focal_px=1000.0,
                                                                  repair_flips=False)).clip.joints, joints).mean()
    fit = fit_track(reported, cfg)
    err_fixed = aligned_joint_error(fit.clip.joints, joints).mean()
    assert fit.flipped.sum() == found.sum()
    assert err_plain > 2 * err_fixed and err_fixed < err_truth + 0.02


def _yawed(world: np.ndarray, yaw: float) -> np.ndarray:
    """Hip-centred camera-frame landmarks (33, 3) turned about the camera's vertical to ``facing_yaw`` = yaw."""
    a = yaw - facing_yaw(world[None])[0]
    c, s = np.cos(a), np.sin(a)
    return world @ np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]).T


def test_a_swap_spread_over_frames_through_profile_is_found(rpgkit_data):
    """What MediaPipe did on the rendered CR7 turn: the leg labels swap one frame before the torso's,
    whose yaw slides back through profile (119, 93, 45, 26 deg while the body went 141 -> 155)."""
    from dataclasses import replace

    joints = _turning_joints(rpgkit_data)
    R, eye = camera_looking_at(joints[0, 0], 4.5, 1.2)
    pin = PinholeCamera.default_for(1280, 720, focal_px=1000.0)
    truth = synthetic_track(joints, 30.0, pin, R, eye, (1280, 720), noise_px=1.0, noise_m=0.01)
    yaw = facing_yaw(truth.world_xyz)
    m = int(np.flatnonzero(np.cos(yaw) < -0.75)[0])  # followed well past profile, then mirrored
    wrong = np.zeros(truth.num_frames, bool)
    wrong[m:] = True
    rep = mirror_frames(truth, wrong)
    legs = [LM[f"{s}_{n}"] for s in ("left", "right") for n in ("knee", "ankle", "heel", "foot_index")]
    upper = [k for k in range(33) if k not in legs]
    img, wld = rep.image_xy.copy(), rep.world_xyz.copy()
    img[m, upper] = truth.image_xy[m, upper]  # frame m: legs swapped, torso and arms not yet
    wld[m, upper] = _yawed(truth.world_xyz[m], np.pi / 2)[upper]  # ... with the torso in profile
    wld[m + 1, upper] = _yawed(wld[m + 1], facing_yaw(wld[m + 1][None])[0] + np.deg2rad(15.0))[upper]
    rep = replace(rep, image_xy=img, world_xyz=wld)
    assert abs(np.degrees(facing_yaw(rep.world_xyz)[m]) - 90.0) < 1.0
    # frame by frame, staying and switching cost the same turn through profile, and the image cue is
    # split over two frames: a search that must use every frame left the whole turn as reported
    assert not detect_flips(rep, rep.detected, FlipConfig(max_skip=0)).any()
    found, skipped = flip_search(rep, rep.detected)
    assert np.flatnonzero(skipped).tolist() == [m] and (found == wrong)[np.arange(len(wrong)) != m].all()
    cfg = FitConfig(height_m=1.7, focal_px=1000.0)
    err_truth = aligned_joint_error(fit_track(truth, cfg).clip.joints, joints).mean()
    err_fixed = aligned_joint_error(fit_track(rep, cfg).clip.joints, joints).mean()
    err_plain = aligned_joint_error(fit_track(rep, replace(cfg, flips=FlipConfig(max_skip=0))).clip.joints,
                                    joints).mean()
    assert err_fixed < err_truth + 0.02 and err_plain > 3 * err_fixed  # metres


def test_a_mirror_keeps_the_body_upright_under_a_camera_looking_down(rpgkit_data):
    """The repair reflects depth through the body's vertical plane, not the image plane: seen from 2.5 m
    up (about 20 deg down), reflecting the depth would tilt a standing body by twice that."""
    joints = _turning_joints(rpgkit_data)[:30]  # before the turn: standing, kicking
    R, eye = camera_looking_at(joints[0, 0], 4.5, 2.5)
    tr = synthetic_track(joints, 30.0, PinholeCamera.default_for(1280, 720), R, eye, (1280, 720))
    flipped = np.arange(30) >= 15
    up = body_up(tr.world_xyz, ~flipped)
    pitch = np.degrees(np.arcsin(-up[2]))  # the up axis leans towards the camera by about the pitch
    assert 15.0 < pitch < 25.0
    mirrored = mirror_frames(tr, flipped)

    def tilt(a, b):
        return np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0)))

    assert tilt(body_up(mirrored.world_xyz, flipped), up) < 1.0
    depth_only = tr.world_xyz[flipped][:, MIRROR_LANDMARKS] * np.array([1.0, 1.0, -1.0])
    assert tilt(body_up(depth_only, np.ones(15, bool)), up) > 1.8 * pitch  # what the image-plane mirror did
    yaw, yaw_m = facing_yaw(tr.world_xyz[flipped]), facing_yaw(mirrored.world_xyz[flipped])
    assert np.abs(np.angle(np.exp(1j * (yaw_m - (np.pi - yaw))))).max() < np.deg2rad(5.0)  # facing mirrored
    np.testing.assert_allclose(mirror_frames(mirrored, flipped, up).world_xyz, tr.world_xyz, atol=1e-12)
    np.testing.assert_array_equal(mirrored.image_xy[flipped], tr.image_xy[flipped][:, MIRROR_LANDMARKS])


def test_no_flip_is_reported_on_a_clip_that_does_not_turn(rpgkit_data):
    joints = _turning_joints(rpgkit_data)[:30]
    R, eye = camera_looking_at(joints[0, 0], 4.5, 1.2, azimuth_deg=25.0)
    tr = synthetic_track(joints, 30.0, PinholeCamera.default_for(1280, 720), R, eye, (1280, 720), 2.0, 0.02)
    assert not detect_flips(tr, tr.detected).any()
