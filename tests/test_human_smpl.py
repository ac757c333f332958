"""SMPL-24 tree, built-in skeleton, FK against ASAP's own joints, and body-model files."""

from __future__ import annotations

import pickle
import sys
import types

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rpgkit.errors import MotionFormatError
from rpgkit.human import smpl
from rpgkit.human.body_model import load_body_model


def test_tree_is_the_smpl_tree():
    assert len(smpl.JOINT_NAMES) == 24 and smpl.JOINT_NAMES[0] == "pelvis" and smpl.JOINT_NAMES[23] == "right_hand"
    assert smpl.PARENTS == (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)
    assert all(smpl.PARENTS[k] < k for k in range(1, 24))


def test_builtin_rest_skeleton_is_upright_symmetric_and_scales():
    off = smpl.builtin_offsets(height=1.75)
    p = smpl.rest_joints(off)
    assert smpl.stature(off) == pytest.approx(1.75)
    assert p[15, 2] > p[12, 2] > p[9, 2] > p[0, 2] > p[4, 2] > p[7, 2]  # head above ... above ankle
    assert p[1, 0] > p[0, 0] > p[2, 0]  # left is +x
    assert p[10, 1] < p[7, 1]  # toes point forward, -y
    left, right = off[[4, 7, 16, 18, 20]], off[[5, 8, 17, 19, 21]]
    np.testing.assert_allclose(left * [-1, 1, 1], right, atol=1e-12)
    thigh = np.linalg.norm(off[4])
    assert 0.33 < thigh < 0.47  # a human thigh at 1.75 m
    np.testing.assert_allclose(smpl.builtin_offsets(height=0.875)[1:], off[1:] / 2)
    assert smpl.stature(smpl.builtin_offsets(betas=np.array([1.0]))) == pytest.approx(1.76)


def test_zero_pose_fk_is_the_rest_skeleton_in_the_smpl_frame():
    off = smpl.builtin_offsets()
    # Identity root rotation leaves the SMPL (y-up) model frame: the rest pose turned back by -90 deg x.
    j = smpl.smpl_fk(np.zeros((1, 72)), np.zeros((1, 3)), off)[0]
    rest = smpl.rest_joints(off)
    np.testing.assert_allclose((j - j[0]) @ smpl.ZUP_FROM_SMPL.T, rest - rest[0], atol=1e-12)
    # The AMASS root (+90 deg about x) gives the z-up rest pose.
    poses = np.zeros((1, 72))
    poses[0, :3] = [np.pi / 2, 0, 0]
    j = smpl.smpl_fk(poses, np.zeros((1, 3)), off)[0]
    np.testing.assert_allclose(j - j[0], rest - rest[0], atol=1e-12)


def test_fk_reproduces_asap_smpl_joints(rpgkit_data):
    """The built-in skeleton is solved from these frames: FK must land within mirror-averaging error."""
    import joblib

    for name in ("kick", "CR7"):
        z = np.load(rpgkit_data / f"asap/smpl/video_{name}_level1_filter_amass.npz")
        pkl = rpgkit_data / f"asap/g1/0-motions_raw_tairantestbed_smpl_video_{name}_level1_filter_amass.pkl"
        ref = next(iter(joblib.load(pkl).values()))["smpl_joints"]
        j = smpl.smpl_fk(z["poses"], z["trans"], smpl.BUILTIN_OFFSETS_ZUP)
        err = j - ref
        err -= err.mean(axis=(0, 1))  # ASAP shifted each clip onto the ground
        assert np.abs(err).max() < 0.025 and np.sqrt((err ** 2).mean()) < 0.008


def test_fk_is_rotation_equivariant():
    rng = np.random.default_rng(0)
    poses = rng.normal(scale=0.4, size=(5, 72))
    trans = rng.normal(size=(5, 3))
    j = smpl.smpl_fk(poses, trans)
    turn = Rotation.from_euler("z", 0.7)
    p2 = poses.copy()
    p2[:, :3] = (turn * Rotation.from_rotvec(poses[:, :3])).as_rotvec()
    pelvis_off = smpl.builtin_offsets()[0]
    t2 = turn.apply(trans + pelvis_off) - pelvis_off
    np.testing.assert_allclose(smpl.smpl_fk(p2, t2), turn.apply(j.reshape(-1, 3)).reshape(j.shape), atol=1e-9)


def _synthetic_model(num_joints: int, rng) -> dict:
    """A tiny SMPL-like model: each joint regressed from its own 3 vertices."""
    V = num_joints * 3
    rest = smpl.rest_joints(smpl.builtin_offsets()) @ smpl.ZUP_FROM_SMPL  # z-up rest -> SMPL frame
    joints = np.concatenate([rest, rng.normal(scale=0.05, size=(num_joints - 24, 3)) + rest[20]])
    joints[22:24] = rest[22:24] if num_joints == 24 else joints[22:24]
    v = np.repeat(joints, 3, axis=0) + rng.normal(scale=0.01, size=(V, 3))
    jr = np.zeros((num_joints, V))
    for k in range(num_joints):
        jr[k, 3 * k:3 * k + 3] = 1 / 3
    sd = rng.normal(scale=0.01, size=(V, 3, 10))
    return {"v_template": v, "shapedirs": sd, "J_regressor": jr, "kintree_table": np.zeros((2, num_joints))}


@pytest.mark.parametrize("num_joints", [24, 52, 55])
def test_body_model_npz_gives_exact_joints_from_betas(tmp_path, num_joints):
    rng = np.random.default_rng(num_joints)
    m = _synthetic_model(num_joints, rng)
    path = tmp_path / "SMPL_NEUTRAL.npz"
    np.savez(path, **m)
    bm = load_body_model(path)
    assert bm.kind == {24: "smpl", 52: "smplh", 55: "smplx"}[num_joints]
    betas = rng.normal(size=10)
    expected = m["J_regressor"] @ (m["v_template"] + m["shapedirs"] @ betas)
    np.testing.assert_allclose(bm.rest_joints_smpl_frame(betas), expected)
    off = bm.offsets(betas)
    hand = {24: 22, 52: 25, 55: 28}[num_joints]
    np.testing.assert_allclose(off[22], (expected[hand] - expected[20]) @ smpl.ZUP_FROM_SMPL.T)
    np.testing.assert_allclose(off[4], (expected[4] - expected[1]) @ smpl.ZUP_FROM_SMPL.T)
    # FK with these offsets at the AMASS root reproduces the regressed rest joints, turned z-up.
    poses = np.zeros((1, 72))
    poses[0, :3] = [np.pi / 2, 0, 0]
    j = smpl.smpl_fk(poses, np.zeros((1, 3)), off)[0]
    np.testing.assert_allclose(j[:22] - j[0], (expected[:22] - expected[0]) @ smpl.ZUP_FROM_SMPL.T, atol=1e-12)


def test_body_model_pkl_with_chumpy_arrays_loads_without_chumpy(tmp_path, monkeypatch):
    import scipy.sparse

    rng = np.random.default_rng(1)
    m = _synthetic_model(24, rng)
    # Fake the chumpy class only while pickling, as the official files were written with it.
    ch_mod = types.ModuleType("chumpy.ch")

    class Ch:
        def __init__(self, x):
            self.x = x

        def __reduce__(self):
            return (Ch, (None,), {"x": self.x, "_cache": {}})

    Ch.__module__ = "chumpy.ch"
    Ch.__qualname__ = "Ch"
    ch_mod.Ch = Ch
    monkeypatch.setitem(sys.modules, "chumpy", types.ModuleType("chumpy"))
    monkeypatch.setitem(sys.modules, "chumpy.ch", ch_mod)
    data = {"v_template": m["v_template"], "shapedirs": Ch(m["shapedirs"]),
            "J_regressor": scipy.sparse.csc_matrix(m["J_regressor"]), "kintree_table": m["kintree_table"]}
    path = tmp_path / "basicmodel_neutral.pkl"
    path.write_bytes(pickle.dumps(data, protocol=2))
    monkeypatch.delitem(sys.modules, "chumpy.ch")
    monkeypatch.delitem(sys.modules, "chumpy")
    bm = load_body_model(path)
    betas = rng.normal(size=10)
    np.testing.assert_allclose(bm.rest_joints_smpl_frame(betas),
                               m["J_regressor"] @ (m["v_template"] + m["shapedirs"] @ betas))


def test_body_model_refuses_code_and_names_missing_fields(tmp_path):
    evil = tmp_path / "evil.pkl"
    evil.write_bytes(pickle.dumps({"v_template": print}))
    with pytest.raises(MotionFormatError, match="evil.pkl"):
        load_body_model(evil)
    partial = tmp_path / "partial.npz"
    np.savez(partial, v_template=np.zeros((3, 3)))
    with pytest.raises(MotionFormatError, match="shapedirs"):
        load_body_model(partial)
