"""Motion importers/exporters on the real ASAP/PBHC files, round trips, the restricted unpickler and
clear errors for bad input."""

from __future__ import annotations

import os
import pickle
from dataclasses import replace
from pathlib import Path

import joblib
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rpgkit.errors import MotionFormatError, UnknownNameError
from rpgkit.motionlib import FORMATS, RobotMotion, export_motion, import_motion, import_motions
from rpgkit.motionlib.derive import foot_contact
from rpgkit.motionlib.io import detect_format
from rpgkit.motionlib.io.asap_pkl import pose_aa
from rpgkit.motionlib.io.mjlab_npz import MJLAB_BODY_NAMES, isaaclab_joint_names, read_mjlab_npz
from rpgkit.motionlib.io.safe_pickle import UnsafePickleError, safe_load_pickle
from rpgkit.robot import g1

ASAP_FRAMES = {"CR7_level1": 119, "jump_forward_level1": 113, "kick_level1": 119, "side_jump_level1": 92}
PBHC_FRAMES = {"Hooks_punch": 175, "Horse-stance_punch": 200, "Side_kick": 179}


def real_files(data: Path) -> list[Path]:
    return sorted((data / "asap" / "g1").glob("*.pkl")) + sorted((data / "pbhc").glob("*.pkl"))


@pytest.fixture(scope="module")
def hooks(rpgkit_data) -> RobotMotion:
    return import_motion(rpgkit_data / "pbhc" / "Hooks_punch.pkl")


def test_every_real_file_imports(rpgkit_data):
    files = real_files(rpgkit_data)
    assert len(files) == 7
    seen = {}
    for f in files:
        assert detect_format(f) == "asap"
        m = import_motion(f)
        T = m.num_frames
        assert m.robot == "g1_23dof" and m.joint_names == g1.JOINT_NAMES_23 and m.fps == 30.0
        assert m.joint_pos.shape == (T, 23) and m.root_pos.shape == (T, 3) and m.root_quat.shape == (T, 4)
        assert np.allclose(np.linalg.norm(m.root_quat, axis=1), 1.0, atol=1e-5)
        # Every clip starts standing: pelvis ~0.8 m high and upright (a quaternion read in the wrong
        # order would tip it over).
        assert 0.6 < m.root_pos[0, 2] < 1.0
        up = Rotation.from_quat(m.root_quat[0, [1, 2, 3, 0]]).apply([0.0, 0.0, 1.0])
        assert up[2] > np.cos(np.radians(30))
        seen[m.skill] = T
        if "pbhc" in str(f):
            assert m.contact is not None and m.contact.shape == (T, 2)
        else:
            assert m.contact is None and m.meta["smpl_joints"].shape == (T, 24, 3)
    assert seen == {**ASAP_FRAMES, **PBHC_FRAMES}


def test_root_quat_is_converted_from_xyzw(rpgkit_data):
    f = rpgkit_data / "pbhc" / "Side_kick.pkl"
    raw = next(iter(safe_load_pickle(f).values()))
    m = import_motion(f)
    assert np.array_equal(m.root_quat, raw["root_rot"][:, [3, 0, 1, 2]].astype(np.float64))


def test_pose_aa_recomputed_from_model_axes_matches_files(rpgkit_data):
    # pose_aa = [root rotvec, dof * joint axis, 3 zeros]: our axes come from the robot model.
    for f in real_files(rpgkit_data):
        raw = next(iter(safe_load_pickle(f).values()))
        assert np.allclose(pose_aa(import_motion(f)), raw["pose_aa"], atol=1e-6), f.name


def test_our_fk_matches_phc_keypoints_of_asap_files(rpgkit_data):
    # ASAP pkl carry the SMPL joints the PHC retargeter fitted the robot to. If joint order, axes or
    # the root quaternion convention were wrong, the robot's points would be decimetres off.
    pairs = {"pelvis": 0, "left_knee_link": 4, "left_ankle_roll_link": 7, "right_knee_link": 5,
             "right_ankle_roll_link": 8, "left_elbow_link": 18, "left_hand_link": 22, "right_elbow_link": 19,
             "right_hand_link": 23, "head_link": 15}
    for f in sorted((rpgkit_data / "asap" / "g1").glob("*.pkl")):
        m = import_motion(f).with_bodies()
        ours = m.body_pos_w[:, [m.body_names.index(n) for n in pairs]]
        theirs = m.meta["smpl_joints"][:, list(pairs.values())]
        err = np.linalg.norm(ours - theirs, axis=-1).mean(axis=0)
        assert err.max() < 0.06 and err.mean() < 0.035, (f.name, err)


def test_derived_contact_agrees_with_pbhc_contact_mask(rpgkit_data):
    for f in sorted((rpgkit_data / "pbhc").glob("*.pkl")):
        m = import_motion(f).with_bodies()
        feet = [m.body_names.index(n) for n in g1.FEET_BODY_NAMES]
        ours = foot_contact(m.body_pos_w[:, feet], m.fps)
        known = m.contact != 0.5  # PBHC marks its interpolated lead-in/out frames 0.5
        agree = (ours == m.contact)[known].mean()
        assert agree > 0.85, (f.name, agree)


@pytest.mark.parametrize("fmt,ext", [("asap", ".pkl"), ("rpgkit", ".npz"), ("mjlab", ".npz"),
                                     ("lafan_csv", ".csv"), ("gmr", ".pkl")])
def test_round_trip(hooks, tmp_path, fmt, ext):
    path = export_motion(hooks, tmp_path / f"clip{ext}", fmt=fmt)
    assert detect_format(path) == fmt
    back = import_motion(path, robot="g1_23dof")
    # Joint angles and root position are stored exactly; quaternions from mjlab's FK to float32.
    assert np.array_equal(back.joint_pos, hooks.joint_pos)
    assert np.array_equal(back.root_pos, hooks.root_pos)
    assert np.allclose(back.root_quat, hooks.root_quat, atol=2e-7, rtol=0)
    assert back.fps == hooks.fps
    if fmt in ("asap", "rpgkit"):
        assert np.array_equal(back.contact, hooks.contact)


def test_asap_export_is_a_humanoidverse_clip(hooks, rpgkit_data, tmp_path):
    export_motion(hooks, tmp_path / "h.pkl")
    ours = joblib.load(tmp_path / "h.pkl")  # our own file: plain joblib is fine here
    theirs = joblib.load(rpgkit_data / "pbhc" / "Hooks_punch.pkl")
    (k1, a), (k2, b) = next(iter(ours.items())), next(iter(theirs.items()))
    assert k1 == k2 and set(a) == set(b)
    for key in b:
        if key == "fps":
            assert a[key] == b[key] == 30
        else:
            assert a[key].shape == b[key].shape and a[key].dtype == b[key].dtype, key
            assert np.allclose(a[key], b[key], atol=2e-7), key


def test_multi_clip_pkl(hooks, tmp_path):
    kick = replace(hooks, meta={"key": "second"}, skill="kick")
    export_motion([hooks, kick], tmp_path / "two.pkl")
    clips = import_motions(tmp_path / "two.pkl")
    assert [c.meta["key"] for c in clips] == [hooks.meta["key"], "second"]
    with pytest.raises(MotionFormatError, match="holds 2 clips.*import_motions"):
        import_motion(tmp_path / "two.pkl")


def test_mjlab_bodies_match_our_fk(hooks, tmp_path):
    export_motion(hooks, tmp_path / "m.npz", fmt="mjlab")
    z = np.load(tmp_path / "m.npz")
    assert z["joint_pos"].shape == (175, 29) and z["body_pos_w"].shape == (175, 30, 4 - 1)
    assert z["body_quat_w"].shape == (175, 30, 4) and z["body_lin_vel_w"].shape == (175, 30, 3)
    m = read_mjlab_npz(tmp_path / "m.npz")
    assert m.robot == "g1_29dof"
    ours = m.with_bodies()
    names = [n for n in ours.body_names if n in MJLAB_BODY_NAMES]
    assert len(names) == 24
    a = ours.body_pos_w[:, [ours.body_names.index(n) for n in names]]
    b = m.meta["file_body_pos_w"][:, [MJLAB_BODY_NAMES.index(n) for n in names]]
    assert np.abs(a - b).max() < 1e-6
    # mjlab's own files carry no names: bodies are inferred from the joint order
    np.savez(tmp_path / "bare.npz", **{k: v for k, v in z.items() if not k.endswith("_names")})
    assert read_mjlab_npz(tmp_path / "bare.npz").meta["file_body_names"] == MJLAB_BODY_NAMES


def test_mjlab_isaaclab_joint_order(hooks, tmp_path):
    order = isaaclab_joint_names("g1_29dof")
    assert order[:3] == ("left_hip_pitch_joint", "right_hip_pitch_joint", "waist_yaw_joint")
    m29 = import_motion(export_motion(hooks, tmp_path / "a.npz", fmt="mjlab"))
    z = dict(np.load(tmp_path / "a.npz"))
    z["joint_pos"] = m29.joint_pos[:, [g1.JOINT_NAMES_29.index(n) for n in order]]
    del z["joint_names"]
    np.savez(tmp_path / "isaac.npz", **z)
    back = read_mjlab_npz(tmp_path / "isaac.npz", joint_order="isaaclab")
    assert np.array_equal(back.joint_pos, m29.joint_pos)
    with pytest.raises(UnknownNameError, match="valid joint orders"):
        read_mjlab_npz(tmp_path / "isaac.npz", joint_order="urdf")


def test_holosoma_qpos_npz(hooks, tmp_path):
    qpos = np.concatenate([hooks.root_pos, hooks.root_quat, hooks.joint_pos], axis=1)  # 23-DOF: 7 + 23
    np.savez(tmp_path / "q.npz", qpos=qpos, fps=np.array(30))
    assert detect_format(tmp_path / "q.npz") == "mjlab"
    m = import_motion(tmp_path / "q.npz")
    assert m.robot == "g1_23dof" and np.array_equal(m.joint_pos, hooks.joint_pos)
    assert np.array_equal(m.root_quat, hooks.root_quat)


def test_lafan_csv_29_to_23(hooks, tmp_path):
    m = replace(import_motion(export_motion(hooks, tmp_path / "a.npz", fmt="mjlab")), skill="x")
    q = m.joint_pos.copy()
    q[:, [g1.JOINT_NAMES_29.index(n) for n in g1.WRIST_JOINT_NAMES]] = 0.3  # wrists move in the csv
    export_motion(replace(m, joint_pos=q), tmp_path / "clip.csv")
    rows = np.loadtxt(tmp_path / "clip.csv", delimiter=",")
    assert rows.shape == (175, 36)
    assert np.allclose(rows[:, 3:7], hooks.root_quat[:, [1, 2, 3, 0]])  # xyzw on disk
    m29 = import_motion(tmp_path / "clip.csv")
    assert m29.robot == "g1_29dof" and m29.fps == 30.0
    m23 = import_motion(tmp_path / "clip.csv", robot="g1_23dof")
    assert m23.joint_names == g1.JOINT_NAMES_23 and np.array_equal(m23.joint_pos, hooks.joint_pos)


def test_gmr_pkl_reads_plain_pickle(tmp_path):
    T = 12
    q = np.zeros((T, 29))
    q[:, 3] = 0.4  # left knee
    data = {"fps": 30, "root_pos": np.tile([0.0, 0.0, 0.79], (T, 1)), "root_rot": np.tile([0, 0, 0, 1.0], (T, 1)),
            "dof_pos": q, "local_body_pos": None, "link_body_list": None}
    with open(tmp_path / "gmr.pkl", "wb") as f:
        pickle.dump(data, f)
    m = import_motion(tmp_path / "gmr.pkl")
    assert detect_format(tmp_path / "gmr.pkl") == "gmr"
    assert m.robot == "g1_29dof" and m.joint_pos[0, g1.JOINT_NAMES_29.index("left_knee_joint")] == 0.4
    assert np.array_equal(m.root_quat[0], [1.0, 0, 0, 0])


# ---------------------------------------------------------------- restricted unpickler

class _Hostile:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("writer", ["pickle", "joblib"])
def test_hostile_pickle_runs_nothing(tmp_path, writer):
    marker = tmp_path / "pwned"
    payload = {"clip": {"dof": np.zeros((3, 23)), "root_rot": _Hostile(marker), "root_trans_offset": np.zeros((3, 3))}}
    path = tmp_path / "evil.pkl"
    if writer == "pickle":
        with open(path, "wb") as f:
            pickle.dump(payload, f)
    else:
        joblib.dump(payload, path)
    with pytest.raises(UnsafePickleError, match=r"evil\.pkl.*refusing to load global (posix|os)\.system"):
        import_motion(path)
    assert not marker.exists()
    # the payload is live: an unrestricted load runs it (it only touches a file in tmp_path)
    joblib.load(path) if writer == "joblib" else pickle.loads(path.read_bytes())
    assert marker.exists()


def test_object_arrays_refused(tmp_path):
    joblib.dump({"clip": {"dof": np.array([object()], dtype=object)}}, tmp_path / "obj.pkl")
    with pytest.raises(UnsafePickleError, match="object array|refusing to load global"):
        safe_load_pickle(tmp_path / "obj.pkl")


# ---------------------------------------------------------------- bad input

def _asap_clip(T=5, J=23, **over) -> dict:
    clip = {"root_trans_offset": np.tile([0.0, 0.0, 0.8], (T, 1)), "root_rot": np.tile([0, 0, 0, 1.0], (T, 1)),
            "dof": np.zeros((T, J)), "fps": 30}
    clip.update(over)
    return clip


def test_missing_file_and_unknown_format(tmp_path):
    with pytest.raises(MotionFormatError, match=r"nope\.pkl: file not found"):
        import_motion(tmp_path / "nope.pkl")
    (tmp_path / "x.bvh").write_text("HIERARCHY")
    with pytest.raises(MotionFormatError, match=r"unknown motion file extension '\.bvh'"):
        import_motion(tmp_path / "x.bvh")
    with pytest.raises(UnknownNameError, match="valid motion formats"):
        import_motion(tmp_path / "x.bvh", fmt="bvh")
    assert "asap" in FORMATS


@pytest.mark.parametrize("over,field,msg", [
    ({"dof": np.zeros((5, 22))}, "dof", "expected 23 .* or 29 .* joint columns, got 22"),
    ({"root_rot": np.zeros((5, 3))}, "root_rot", r"expected shape \(T, 4\)"),
    ({"root_trans_offset": np.zeros((4, 3))}, "root_trans_offset", "expected 5 frames"),
    ({"dof": np.full((5, 23), np.nan)}, "joint_pos", "NaN"),
    ({"dof": np.full((5, 23), 45.0)}, "joint_pos", "expected radians, not degrees"),
    ({"root_rot": np.tile([0, 0, 0, 2.0], (5, 1))}, "root_quat", "unit norm"),
])
def test_bad_asap_fields_name_file_and_field(tmp_path, over, field, msg):
    path = tmp_path / "bad.pkl"
    joblib.dump({"bad": _asap_clip(**over)}, path)
    with pytest.raises(MotionFormatError, match=rf"bad\.pkl: field '{field}': .*{msg}"):
        import_motion(path)


def test_missing_field(tmp_path):
    clip = _asap_clip()
    del clip["fps"]
    joblib.dump({"c": clip}, tmp_path / "nofps.pkl")
    with pytest.raises(MotionFormatError, match="nofps.pkl: field 'fps': required field missing"):
        import_motion(tmp_path / "nofps.pkl")


def test_unknown_joint_name_lists_valid(hooks, tmp_path):
    export_motion(hooks, tmp_path / "m.npz", fmt="mjlab")
    z = dict(np.load(tmp_path / "m.npz"))
    z["joint_names"] = np.array(["left_hip_pitch"] + list(z["joint_names"][1:]))
    np.savez(tmp_path / "renamed.npz", **z)
    with pytest.raises(MotionFormatError, match=r"renamed\.npz: field 'joint_names': unknown joints "
                       r"\['left_hip_pitch'\]; valid: \['left_hip_pitch_joint'"):
        import_motion(tmp_path / "renamed.npz")


def test_bad_csv(tmp_path):
    np.savetxt(tmp_path / "short.csv", np.zeros((4, 30)), delimiter=",")
    with pytest.raises(MotionFormatError, match="short.csv: field 'columns': expected 36 columns"):
        import_motion(tmp_path / "short.csv")
    (tmp_path / "header.csv").write_text("x,y,z\n1,2,3\n")
    with pytest.raises(MotionFormatError, match="header.csv: expected 36 comma-separated numbers"):
        import_motion(tmp_path / "header.csv")
