"""Every Bandai BVH and every ASAP SMPL clip retargets cleanly; the CLI works end to end.

Thresholds held on the real inputs (the quality report's definitions, rpgkit.retarget.metrics):
mean keypoint error < 30 mm (the dance, with kneeling, is the worst at ~25 mm), foot sliding <= 2 %
of contact frames, no frame with a point below -1 cm, floating <= 2 % of contact frames, no joint-limit
violation, no self-collision frame, every joint within its G1 speed limit (20-37 rad/s) and < 25
rad/s on the fighting clips. Bandai kick: the kicking ankle rises
above 0.45 m; Bandai punch: a hand reaches > 0.28 m in front of the pelvis and >= 95 % of its
scaled target's reach.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rpgkit.human import read_human_motion
from rpgkit.retarget import REPORT_KEYS, retarget_clip
from rpgkit.retarget.correspondence import KEYPOINT_NAMES

pytestmark = pytest.mark.slow


def _clean(report: dict, name: str) -> None:
    assert tuple(report) == REPORT_KEYS
    assert report["pos_err_mean_mm"] < 30, name
    assert report["foot_slide_frac"] <= 0.02, name
    assert report["penetration_frac"] == 0, name
    assert report["float_frac"] <= 0.02, name
    assert report["joint_limit_violations"] == 0, name
    assert report["self_collision_frames"] == 0, name
    assert report["max_joint_vel"] < 37.0 + 1e-6, name  # the G1's fastest motor speed limit


def _within_speed_limits(motion) -> None:
    from rpgkit.robot import load_robot

    vel = np.abs(np.diff(motion.joint_pos, axis=0)) * motion.fps
    assert np.all(vel <= load_robot(motion.robot).velocity_limit + 1e-6)


def _forward_reach(motion, t: int, point: str) -> float:
    """Distance [m] of a tracked point in front of the pelvis (along the pelvis x axis) at frame t."""
    from scipy.spatial.transform import Rotation

    i = motion.body_names.index(point)
    R = Rotation.from_quat(motion.root_quat[t], scalar_first=True)
    return float(R.inv().apply(motion.body_pos_w[t, i] - motion.root_pos[t])[0])


def test_every_bandai_bvh_retargets_cleanly(rpgkit_data):
    for path in sorted((rpgkit_data / "bandai").glob("*.bvh")):
        clip = read_human_motion(path)
        res = retarget_clip(clip, skill="x")
        _clean(res.report, path.name)
        m = res.motion
        assert m.num_frames == clip.num_frames and m.contact.shape == (m.num_frames, 2)
        assert m.body_pos_w.shape == (m.num_frames, 27, 3)
        _within_speed_limits(m)
        if any(w in path.name for w in ("kick", "punch", "slash")):
            assert res.report["max_joint_vel"] < 25, path.name
        if "kick" in path.name:
            ankles = [m.body_names.index(f"{s}_ankle_roll_link") for s in ("left", "right")]
            assert m.body_pos_w[:, ankles, 2].max() > 0.45
        if "punch" in path.name:
            reach = max(_forward_reach(m, t, f"{s}_hand_link") for t in range(m.num_frames)
                        for s in ("left", "right"))
            k = KEYPOINT_NAMES.index("left_hand_link"), KEYPOINT_NAMES.index("right_hand_link")
            wanted = max(_forward_reach(replace(m, body_pos_w=res.targets.pos[:, k], body_names=(
                "left_hand_link", "right_hand_link")), t, f"{s}_hand_link")
                for t in range(m.num_frames) for s in ("left", "right"))
            assert reach > 0.28 and reach > 0.95 * wanted


def test_every_asap_clip_retargets_cleanly_and_beats_phc_on_contacts(rpgkit_data):
    from rpgkit.motionlib.io import import_motion
    from rpgkit.retarget import quality_report

    for path in sorted((rpgkit_data / "asap/smpl").glob("*.npz")):
        clip = read_human_motion(path)
        res = retarget_clip(clip)
        _clean(res.report, path.name)
        phc = import_motion(rpgkit_data / f"asap/g1/0-motions_raw_tairantestbed_smpl_{path.stem}.pkl")
        r_phc = quality_report(phc, targets=res.targets, contact=res.human_contact, align_xy=True)
        for k in ("foot_slide_frac", "penetration_frac", "float_frac"):
            assert res.report[k] <= r_phc[k], (path.name, k)
        assert res.report["pos_err_mean_mm"] < r_phc["pos_err_mean_mm"]


def test_cli_file_and_folder(rpgkit_data, tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    clip = read_human_motion(rpgkit_data / "bandai/dataset-1_punch_normal_001.bvh").slice(0, 40)
    clip.save(src / "punch_a.npz")
    read_human_motion(rpgkit_data / "asap/smpl/video_kick_level1_filter_amass.npz").slice(0, 30).save(
        src / "sub" / "kick_b.npz")
    cli = [str(Path(sys.executable).with_name("rpgkit"))]
    run = lambda *a: subprocess.run([*cli, *map(str, a)], check=False, capture_output=True, text=True)  # noqa: E731
    out = tmp_path / "one.npz"
    r = run("retarget", src / "punch_a.npz", "-o", out, "--report", tmp_path / "one.json", "--robot", "g1_29dof")
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "one.json").read_text())
    assert tuple(rep) == REPORT_KEYS and rep["frames"] == 40 and "pos_err_mean_mm" in r.stdout
    from rpgkit.motionlib import load_motion

    m = load_motion(out)
    assert m.robot == "g1_29dof" and m.skill == "punch" and m.contact is not None
    r = run("retarget", src, "-o", tmp_path / "out", "--workers", "2", "--report", tmp_path / "all.json")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out/punch_a.npz").is_file() and (tmp_path / "out/sub/kick_b.npz").is_file()
    assert len(json.loads((tmp_path / "all.json").read_text())) == 2
    r = run("retarget", src, "-o", tmp_path / "out")  # resumes: both outputs exist
    assert r.returncode == 0 and "output exists" in r.stdout
    r = run("retarget", src / "punch_a.npz", "--format", "fbx")
    assert r.returncode == 2 and "valid formats" in r.stderr


def test_preview_frame_shows_robot_and_human(rpgkit_data, tmp_path):
    from rpgkit.retarget.preview import render_frames

    clip = read_human_motion(rpgkit_data / "bandai/dataset-1_kick_normal_001.bvh").slice(0, 5)
    res = retarget_clip(clip)
    img = next(render_frames(res.motion, clip, [0], 320, 180))
    assert img.shape == (180, 320, 3)
    orange = (img[..., 0] > 180) & (img[..., 1] > 80) & (img[..., 1] < 190) & (img[..., 2] < 90)
    grey = (np.abs(img[..., 0].astype(int) - img[..., 2]) < 12) & (img[..., 0] > 150)
    assert orange.sum() > 50 and grey.sum() > 50  # the human skeleton and the robot are both drawn
