"""Foot-skate cleaning (rpgkit/motionlib/feet.py): real PBHC clip, a synthetic clip, manifest option, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.errors import MotionFormatError
from rpgkit.motionlib import MotionLib, RobotMotion, import_motions, load_motion
from rpgkit.motionlib.feet import LEG_JOINTS, clean_feet
from rpgkit.robot import g1, load_robot

LEGS = [n for leg in LEG_JOINTS for n in leg]


def _step_clip(T: int = 60) -> RobotMotion:
    """Standing G1 (default pose) waving its arms and lifting the right foot straight up: no foot slides."""
    names = g1.JOINT_NAMES_23
    robot = load_robot("g1_23dof")
    q = np.tile(robot.default_joint_pos, (T, 1))
    t = np.arange(T) / 30.0
    q[:, names.index("left_shoulder_pitch_joint")] += 0.6 * np.sin(2 * np.pi * t)
    q[:, names.index("right_elbow_joint")] += 0.4 * np.sin(3 * np.pi * t)
    u = np.clip((np.arange(T) - 20) / 16.0, 0, 1)
    lift = 0.5 * np.sin(np.pi * u) ** 2  # frames 20..36; hip -a, knee +2a, ankle -a: thigh and shin of
    q[:, names.index("right_hip_pitch_joint")] -= lift  # about equal length, so the foot rises flat and
    q[:, names.index("right_knee_joint")] += 2 * lift  # nearly straight up
    q[:, names.index("right_ankle_pitch_joint")] -= lift
    return RobotMotion(fps=30.0, robot="g1_23dof", joint_names=names, joint_pos=q,
                       root_pos=np.tile([0.0, 0.0, 0.79], (T, 1)), root_quat=np.tile([1.0, 0, 0, 0], (T, 1)),
                       skill="step")


@pytest.mark.slow
def test_punch_feet_stop_sliding_and_only_the_legs_change(rpgkit_data):
    m = import_motions(rpgkit_data / "pbhc" / "Hooks_punch.pkl")[0]
    out, rep = clean_feet(m)
    for side in ("left", "right"):
        f = rep["feet"][side]
        assert f["skate_low_m"]["before"] > 0.5  # the brief's measure: 0.72 / 0.79 m
        assert f["skate_contact_m"]["after"] < 0.02, f
        assert f["contact_xy_off_pin_mm_max"] < 5.0, f
        assert f["contact_runs"] >= 3 and f["swings"] == f["contact_runs"] - 1
    assert rep["ik_residual"]["contact"]["pos_mm"] < 5.0 and rep["ik_residual"]["contact"]["rot_deg"] < 3.0, rep
    robot = load_robot(m.robot)
    legs = [m.joint_names.index(n) for n in LEGS]
    lo, up = robot.joint_lower[legs], robot.joint_upper[legs]
    assert np.all(out.joint_pos[:, legs] >= lo - 1e-9) and np.all(out.joint_pos[:, legs] <= up + 1e-9)
    others = [j for j in range(len(m.joint_names)) if j not in legs]
    assert np.array_equal(out.joint_pos[:, others], m.joint_pos[:, others])
    assert np.array_equal(out.root_pos, m.root_pos) and np.array_equal(out.root_quat, m.root_quat)
    assert not np.array_equal(out.joint_pos[:, legs], m.joint_pos[:, legs])
    # re-solved legs stay under the G1's joint speed limits (knee 20 rad/s)
    peak = rep["peak_leg_joint_speed"]["after"]
    assert peak["rad_s"] < robot.velocity_limit[robot.joint_index(peak["joint"])], peak


def test_a_clip_without_skating_comes_back_nearly_unchanged():
    m = _step_clip()
    out, rep = clean_feet(m)
    names = m.joint_names
    left = [names.index(n) for n in LEG_JOINTS[0]]
    right = [names.index(n) for n in LEG_JOINTS[1]]
    assert rep["feet"]["left"]["contact_runs"] == 1 and rep["feet"]["left"]["swings"] == 0
    assert rep["feet"]["right"]["contact_runs"] == 2 and rep["feet"]["right"]["swings"] == 1
    assert np.abs(out.joint_pos[:, left] - m.joint_pos[:, left]).max() < 1e-6  # flat, still: already pinned
    # the right leg: unchanged away from the lift (frames 20..36); around it the first/last few cm of
    # the lift count as contact and are held on the floor
    change = np.abs(out.joint_pos[:, right] - m.joint_pos[:, right]).max(axis=1)
    assert change[:18].max() < 1e-6 and change[39:].max() < 1e-6, change
    assert change.max() < 0.1, change
    others = [j for j in range(len(names)) if j not in left + right]
    assert np.array_equal(out.joint_pos[:, others], m.joint_pos[:, others])
    assert rep["ik_residual"]["all"]["pos_mm"] < 1.0 and rep["ik_residual"]["all"]["rot_deg"] < 0.5
    assert rep["feet"]["right"]["skate_contact_m"]["before"] < 0.01
    assert rep["feet"]["right"]["skate_contact_m"]["after"] < 1e-3


def _manifest(tmp_path, feet: str):
    _step_clip().save(tmp_path / "step.npz")
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump({"motions": [{"file": "step.npz", "skill": "step", "feet": feet}]}))
    return path


def test_manifest_feet_option_cleans_at_load_and_refuses_unknown_values(tmp_path):
    lib = MotionLib.load(_manifest(tmp_path, "clean"))
    assert lib.num_motions == 1 and lib.motions[0].meta.get("feet") == "clean"
    raw = MotionLib.load(_manifest(tmp_path, "raw"))
    assert "feet" not in raw.motions[0].meta
    with pytest.raises(MotionFormatError, match=r"motions\[0\]\.feet.*'pinned'.*valid: \['raw', 'clean'\]"):
        MotionLib.load(_manifest(tmp_path, "pinned"))


def test_the_evaluator_scores_against_the_clip_the_manifest_asks_for(tmp_path):
    """`rpgkit eval --motions` honours `feet:` as training does (it used to score every run on the raw clip)."""
    from rpgkit.errors import RpgkitError
    from rpgkit.eval.evaluate import load_skill_motions, load_skills

    lib = MotionLib.load(_manifest(tmp_path, "clean"))
    skills = load_skills(_manifest(tmp_path, "clean"))
    assert [s.feet for s in skills] == ["clean"]
    clean = load_skill_motions(skills, ground=False)[0]
    np.testing.assert_array_equal(clean.joint_pos, lib.motions[0].joint_pos)
    raw = load_skill_motions(load_skills(_manifest(tmp_path, "raw")), ground=False)[0]
    assert np.abs(clean.joint_pos - raw.joint_pos).max() > 1e-3  # the legs were re-solved
    bad_feet = r"field 'motions\[0\]\.feet': unknown value 'pinned'; valid: \['raw', 'clean'\]"
    with pytest.raises(RpgkitError, match=bad_feet):
        load_skills(_manifest(tmp_path, "pinned"))


def test_cli_clean_round_trip(tmp_path):
    src = tmp_path / "step.npz"
    _step_clip().save(src)
    out, rep = tmp_path / "clean.npz", tmp_path / "r.json"
    r = CliRunner().invoke(app, ["motion", "clean", str(src), "-o", str(out), "--report", str(rep)])
    assert r.exit_code == 0, r.output
    m, c = load_motion(src), load_motion(out)
    assert c.num_frames == m.num_frames and c.body_pos_w is not None and c.contact is not None
    assert np.array_equal(c.root_pos, m.root_pos)
    report = json.loads(rep.read_text())
    assert report["feet"]["right"]["swings"] == 1 and report["ik_residual"]["all"]["pos_mm"] < 1.0
    r = CliRunner().invoke(app, ["motion", "clean", str(out), "-o", str(out)])
    assert r.exit_code == 2 and "overwrite the input" in r.output
    r = CliRunner().invoke(app, ["motion", "clean", str(src), "-o", str(tmp_path / "x.pkl")])
    assert r.exit_code == 2 and ".npz" in r.output and not (tmp_path / "x.pkl").exists()
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    r = CliRunner().invoke(app, ["motion", "clean", str(tmp_path / "bad.npz"), "-o", str(tmp_path / "y.npz")])
    assert r.exit_code == 2 and "bad.npz" in r.output and len(r.output.strip().splitlines()) == 1


def test_rpg_fight_clean_manifest_is_rpg_fight_with_every_clip_cleaned():
    from pathlib import Path

    here = Path(__file__).resolve().parents[1] / "datasets" / "manifests"
    raw = yaml.safe_load((here / "rpg_fight.yaml").read_text())["motions"]
    clean = yaml.safe_load((here / "rpg_fight_clean.yaml").read_text())["motions"]
    assert [{k: v for k, v in e.items() if k != "feet"} for e in clean] == raw
    assert all(e["feet"] == "clean" for e in clean)
