"""``rpgkit motion info | convert | render`` through typer's CliRunner."""

from __future__ import annotations

import joblib
import numpy as np
import pytest
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.motionlib import RobotMotion, import_motion, load_motion
from rpgkit.robot import g1

runner = CliRunner()


def _text(result) -> str:
    """CLI output with rich's line wrapping undone."""
    return " ".join(result.output.split())


def _tiny(T=4, over_limit=False) -> RobotMotion:
    q = np.zeros((T, 23))
    q[:, 3] = np.linspace(0.2, 0.6, T)  # left knee bends
    if over_limit:
        q[1, g1.JOINT_NAMES_23.index("left_ankle_roll_joint")] = 0.5  # limit is 0.2618
    return RobotMotion(fps=30.0, robot="g1_23dof", joint_names=g1.JOINT_NAMES_23, joint_pos=q,
                       root_pos=np.tile([0.0, 0.0, 0.78], (T, 1)), root_quat=np.tile([1.0, 0, 0, 0], (T, 1)),
                       skill="tiny")


def test_info_reports_limits_speed_and_contact(tmp_path):
    _tiny(over_limit=True).save(tmp_path / "m.npz")
    r = runner.invoke(app, ["motion", "info", str(tmp_path / "m.npz")])
    assert r.exit_code == 0, r.output
    assert "fps 30" in r.output and "duration 0.100 s" in r.output and "frames 4" in r.output
    assert "joint-limit violations: 1 joints (left_ankle_roll_joint)" in r.output
    # left knee: 0.4 rad over 0.1 s -> 4 rad/s; the ankle spike of 0.5 rad at frame 1: one-sided
    # difference at frame 0 gives 0.5 * 30 = 15 rad/s (central at frame 2: 7.5).
    assert "peak joint speed: 15.00 rad/s (left_ankle_roll_joint)" in r.output
    assert "foot contact share" in r.output and "derived" in r.output


def test_info_real_pbhc(rpgkit_data):
    r = runner.invoke(app, ["motion", "info", str(rpgkit_data / "pbhc" / "Hooks_punch.pkl")])
    assert r.exit_code == 0, r.output
    assert "frames 175" in r.output and "duration 5.800 s" in r.output and "(file; 60 frames unknown)" in r.output
    assert "joint-limit violations: 0 joints" in r.output


def test_convert_between_formats(rpgkit_data, tmp_path):
    src = rpgkit_data / "pbhc" / "Side_kick.pkl"
    for out, extra in (("a.npz", []), ("b.npz", ["--format", "mjlab"]), ("c.pkl", []), ("d.csv", [])):
        r = runner.invoke(app, ["motion", "convert", str(src), str(tmp_path / out), *extra])
        assert r.exit_code == 0, r.output
        assert f"wrote {tmp_path / out}" in r.output.replace("\n", "")
    orig = import_motion(src)
    a = load_motion(tmp_path / "a.npz")
    assert a.body_pos_w.shape == (179, 27, 3)  # FK bodies stored
    for name in ("a.npz", "b.npz", "c.pkl", "d.csv"):
        assert np.array_equal(import_motion(tmp_path / name, robot="g1_23dof").joint_pos, orig.joint_pos), name
    # and back from mjlab to ASAP pkl
    r = runner.invoke(app, ["motion", "convert", str(tmp_path / "b.npz"), str(tmp_path / "e.pkl"),
                            "--robot", "g1_23dof"])
    assert r.exit_code == 0, r.output
    assert np.array_equal(import_motion(tmp_path / "e.pkl").joint_pos, orig.joint_pos)


def test_lib_lists_manifest(rpgkit_data, tmp_path):
    (tmp_path / "m.yaml").write_text(f"motions:\n  - {{file: {rpgkit_data / 'pbhc' / 'Side_kick.pkl'}, skill: kick}}\n"
                                     f"  - file: {rpgkit_data / 'pbhc' / 'Hooks_punch.pkl'}\n")
    r = runner.invoke(app, ["motion", "lib", str(tmp_path / "m.yaml")])
    assert r.exit_code == 0, r.output
    assert "2 motions, 2 skills" in r.output and "skills: kick, Hooks_punch" in _text(r)
    r = runner.invoke(app, ["motion", "lib", str(tmp_path / "none.yaml")])
    assert r.exit_code == 2 and "none.yaml: file not found" in _text(r)


def test_clear_errors_exit_2(tmp_path):
    r = runner.invoke(app, ["motion", "info", str(tmp_path / "missing.pkl")])
    assert r.exit_code == 2 and "missing.pkl: file not found" in _text(r)
    r = runner.invoke(app, ["motion", "convert", str(tmp_path / "missing.pkl"), str(tmp_path / "x.npz")])
    assert r.exit_code == 2
    _tiny().save(tmp_path / "m.npz")
    r = runner.invoke(app, ["motion", "convert", str(tmp_path / "m.npz"), str(tmp_path / "x.bvh")])
    assert r.exit_code == 2 and "cannot pick an exporter" in _text(r)
    r = runner.invoke(app, ["motion", "convert", str(tmp_path / "m.npz"), str(tmp_path / "x.npz"), "--format", "fbx"])
    assert r.exit_code == 2 and "valid motion formats" in _text(r)
    clip = {"root_trans_offset": np.zeros((3, 3)), "root_rot": np.tile([0, 0, 0, 1.0], (3, 1)),
            "dof": np.zeros((3, 23)), "fps": 30}
    joblib.dump({"a": clip, "b": clip}, tmp_path / "two.pkl")
    r = runner.invoke(app, ["motion", "info", str(tmp_path / "two.pkl")])
    assert r.exit_code == 2 and "pick one with --clip" in _text(r)
    r = runner.invoke(app, ["motion", "info", str(tmp_path / "two.pkl"), "--clip", "b"])
    assert r.exit_code == 0, r.output


def test_render_gif(tmp_path):
    import imageio.v3 as iio

    _tiny(T=3).save(tmp_path / "m.npz")
    r = runner.invoke(app, ["motion", "render", str(tmp_path / "m.npz"), "-o", str(tmp_path / "m.gif"),
                            "--width", "96", "--height", "72", "--no-shadows"])
    assert r.exit_code == 0, r.output
    frames = iio.imread(tmp_path / "m.gif", index=None)
    assert frames.shape[0] == 3 and frames.shape[1:3] == (72, 96)
    assert frames.std() > 5  # not a blank image: robot and floor are drawn
    r = runner.invoke(app, ["motion", "render", str(tmp_path / "m.npz"), "-o", str(tmp_path / "m.avi")])
    assert r.exit_code == 2 and "valid: ['.mp4', '.gif', '.png']" in _text(r)
    r = runner.invoke(app, ["motion", "render", str(tmp_path / "m.npz"), "-o", str(tmp_path / "sheet.png"),
                            "--width", "64", "--height", "48", "--no-shadows"])
    assert r.exit_code == 0, r.output
    assert iio.imread(tmp_path / "sheet.png").shape == (2 * 48, 4 * 64, 3)  # 8 tiles, 4 per row


@pytest.mark.slow
def test_render_real_punch_mp4(rpgkit_data, tmp_path):
    import imageio.v3 as iio

    out = tmp_path / "hooks.mp4"
    r = runner.invoke(app, ["motion", "render", str(rpgkit_data / "pbhc" / "Hooks_punch.pkl"), "-o", str(out),
                            "--width", "160", "--height", "120", "--fps", "5", "--no-shadows"])
    assert r.exit_code == 0, r.output
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 30 and frames.shape[1:3] == (120, 160)  # 5.8 s at 5 fps
    # the robot moves: the guard pose at 3 s differs from the start pose
    assert np.abs(frames[15].astype(float) - frames[0].astype(float)).mean() > 1.0


def test_motion_cut_keeps_the_time_range(tmp_path):
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "datasets/samples/punch_keyframed.npz"
    m = load_motion(src)
    out = tmp_path / "cut.npz"
    args = ["motion", "cut", str(src), str(out), "--start", "0.5", "--end", "1.5", "--skill", "jab"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    c = load_motion(out)
    i0 = round(0.5 * m.fps)
    assert c.num_frames == round(1.0 * m.fps) + 1 and c.skill == "jab"
    np.testing.assert_array_equal(c.joint_pos, m.joint_pos[i0 : i0 + c.num_frames])
    np.testing.assert_array_equal(c.root_pos, m.root_pos[i0 : i0 + c.num_frames])
    r = CliRunner().invoke(app, ["motion", "cut", str(src), str(tmp_path / "x.npz"), "--start", "2", "--end", "99"])
    assert r.exit_code == 2 and "cut" in r.output and not (tmp_path / "x.npz").exists()
    r = CliRunner().invoke(app, ["motion", "cut", str(out), str(out), "--start", "0"])
    assert r.exit_code == 2 and "overwrite the input" in r.output
