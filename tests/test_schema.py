"""The robot-motion .npz schema: validation errors name the file and field; saving is atomic."""

import dataclasses

import numpy as np
import pytest

from rpgkit.errors import MotionFormatError
from rpgkit.motionlib import load_motion
from rpgkit.samples import punch_sample


@pytest.fixture(scope="module")
def punch():
    return punch_sample()


def test_round_trip_exact(punch, tmp_path):
    path = punch.save(tmp_path / "punch.npz")
    back = load_motion(path)
    assert back.fps == punch.fps and back.robot == "g1_23dof" and back.skill == "punch"
    assert back.joint_names == punch.joint_names and back.body_names == punch.body_names
    for f in ("joint_pos", "root_pos", "root_quat", "body_pos_w", "body_quat_w", "contact"):
        np.testing.assert_array_equal(getattr(back, f), getattr(punch, f))


def test_sample_feet_on_floor_and_punch_reaches(punch):
    n = punch.body_names
    sole = punch.body_pos_w[:, [n.index("left_ankle_roll_link"), n.index("right_ankle_roll_link")], 2] - 0.035
    assert np.abs(sole).max() < 1e-9  # root still, soles on z = 0 the whole clip
    hand = punch.body_pos_w[:, n.index("right_hand_link")]
    assert hand[:, 0].max() - hand[0, 0] > 0.1  # the right fist goes forward
    assert punch.duration == pytest.approx(3.0)


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("joint_pos", lambda m: m.joint_pos[:, :5], r"field 'joint_pos'.*expected shape"),
        ("root_quat", lambda m: m.root_quat * 2, r"field 'root_quat'.*unit norm"),
        ("joint_pos", lambda m: np.degrees(m.joint_pos), r"field 'joint_pos'.*radians"),
        ("root_pos", lambda m: np.where(np.arange(3) == 1, np.nan, m.root_pos), r"field 'root_pos'.*NaN"),
        ("fps", lambda m: -30.0, r"field 'fps'"),
        ("robot", lambda m: "h1", r"field 'robot'.*valid"),
    ],
)
def test_bad_fields_are_named(punch, tmp_path, field, value, match):
    bad = dataclasses.replace(punch, **{field: value(punch)})
    target = tmp_path / "bad.npz"
    with pytest.raises(MotionFormatError, match=match):
        bad.save(target)
    assert not target.exists() and not list(tmp_path.iterdir())  # nothing half-written


def test_unknown_joint_lists_valid_names(punch):
    names = list(punch.joint_names)
    names[3] = "left_knee"
    with pytest.raises(MotionFormatError, match=r"unknown joints \['left_knee'\]; valid joints"):
        dataclasses.replace(punch, joint_names=tuple(names)).validate("x.npz")


def test_load_errors(tmp_path):
    with pytest.raises(MotionFormatError, match="file not found"):
        load_motion(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(MotionFormatError, match="not a readable .npz"):
        load_motion(tmp_path / "junk.npz")
    np.savez(tmp_path / "partial.npz", fps=30.0, robot="g1_23dof")
    with pytest.raises(MotionFormatError, match="field 'joint_names': required field missing"):
        load_motion(tmp_path / "partial.npz")


def test_atomic_write_leaves_nothing_on_error_and_is_readable(tmp_path):
    import stat

    from rpgkit.atomic import write_atomic

    def broken(f):
        f.write(b"partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_atomic(tmp_path / "x.bin", broken)
    assert list(tmp_path.iterdir()) == []
    out = write_atomic(tmp_path / "x.bin", lambda f: f.write(b"ok"))
    assert out.read_bytes() == b"ok" and stat.S_IMODE(out.stat().st_mode) == 0o644
