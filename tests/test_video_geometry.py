"""Landmark map, camera solve, IK and grounding on exact synthetic data and real ASAP SMPL clips."""

from __future__ import annotations

import numpy as np
import pytest

from rpgkit.human import smpl
from rpgkit.video.camera import PinholeCamera, solve_root_translation
from rpgkit.video.grounding import estimate_grounding, image_contacts, pin_feet, sole_heights
from rpgkit.video.ik import _COLUMN, _jacobian, analytic_rotations, bones_smpl_frame, forward, solve_ik
from rpgkit.video.landmarks import DIRECT_JOINTS, SMPL_FROM_LANDMARKS, smpl_confidence, smpl_joints_from_landmarks
from rpgkit.video.pose import LM
from rpgkit.video.synthetic import camera_looking_at, landmarks_from_smpl_joints, synthetic_track

J = {n: i for i, n in enumerate(smpl.JOINT_NAMES)}


def _asap_joints(rpgkit_data, name="kick_level1", height=1.7):
    z = np.load(rpgkit_data / "asap" / "smpl" / f"video_{name}_filter_amass.npz")
    off = smpl.builtin_offsets(height)
    return smpl.smpl_fk(z["poses"], z["trans"], off), z, off


def test_landmark_map_is_affine_and_puts_axial_joints_where_the_rest_skeleton_has_them():
    np.testing.assert_allclose(SMPL_FROM_LANDMARKS.sum(axis=1), 1.0)
    rest = smpl.rest_joints(smpl.BUILTIN_OFFSETS_ZUP)[None]
    lm = landmarks_from_smpl_joints(rest)
    got = smpl_joints_from_landmarks(lm)[0]
    for name in ("pelvis", "spine1", "spine2", "spine3", "neck", "left_collar", "right_collar", "head",
                 "left_foot", "left_hand", "left_knee", "right_wrist"):
        # axial joints lie on the hip-shoulder line in the map; the rest skeleton's neck is 3 cm behind it
        assert np.linalg.norm(got[J[name]] - rest[0, J[name]]) < 0.035, name
    shifted = smpl_joints_from_landmarks(lm + [1.0, -2.0, 3.0])[0]
    np.testing.assert_allclose(shifted - got, np.broadcast_to([1.0, -2.0, 3.0], got.shape), atol=1e-12)
    assert set(DIRECT_JOINTS) == {J[f"{s}_{j}"] for s in ("left", "right")
                                  for j in ("hip", "knee", "ankle", "shoulder", "elbow", "wrist")}


def test_confidence_is_the_least_visible_supporting_landmark():
    vis = np.ones((2, 33))
    vis[1, LM["left_ear"]] = 0.2
    conf = smpl_confidence(vis)
    assert conf[0].min() == 1.0
    assert conf[1, J["head"]] == pytest.approx(0.2)
    assert conf[1, J["left_knee"]] == 1.0


def test_root_translation_is_recovered_exactly_from_projections():
    rng = np.random.default_rng(1)
    cam = PinholeCamera.default_for(1280, 720)
    X = rng.normal(scale=0.4, size=(5, 33, 3))
    t = np.array([[0.3, -0.2, 4.0], [-1.0, 0.1, 3.0], [0.0, 0.0, 6.0], [0.5, 0.5, 2.5], [0.2, -0.4, 5.0]])
    px = cam.project(X + t[:, None])
    np.testing.assert_allclose(solve_root_translation(X, px, np.ones((5, 33)), cam), t, atol=1e-6)
    w = np.ones((5, 33))
    w[2] = 0.0
    assert np.isnan(solve_root_translation(X, px, w, cam)[2]).all()


def test_geometric_jacobian_matches_finite_differences(rpgkit_data):
    joints, z, off = _asap_joints(rpgkit_data)
    bones = bones_smpl_frame(off)
    glob = analytic_rotations(joints[:3], bones)
    local = np.concatenate([glob[:, :1], np.swapaxes(glob[:, smpl.PARENTS[1:]], -1, -2) @ glob[:, 1:]], axis=1)
    pos, glob = forward(local, joints[:3, 0], bones)
    Jac = _jacobian(pos)
    from scipy.spatial.transform import Rotation

    h = 1e-6
    assert Jac.shape == (3, 72, 3 * 19 + 3)  # the 5 end joints' rotations move nothing: no columns
    for j, axis in ((0, 2), (J["left_hip"], 0), (J["spine3"], 1), (J["right_elbow"], 2), (J["left_hand"], 1)):
        w = np.zeros(3)
        w[axis] = h
        g = glob.copy()
        sub = [k for k in range(24) if k == j or _is_ancestor(j, k)]
        g[:, sub] = Rotation.from_rotvec(w).as_matrix() @ g[:, sub]
        loc = np.concatenate([g[:, :1], np.swapaxes(g[:, smpl.PARENTS[1:]], -1, -2) @ g[:, 1:]], axis=1)
        p2, _ = forward(loc, joints[:3, 0], bones)
        fd = (p2 - pos).reshape(3, -1) / h
        if _COLUMN[j] < 0:
            np.testing.assert_allclose(fd, 0.0, atol=1e-5)
        else:
            np.testing.assert_allclose(Jac[:, :, 3 * _COLUMN[j] + axis], fd, atol=1e-5)


def _is_ancestor(a, k):
    p = smpl.PARENTS[k]
    while p >= 0:
        if p == a:
            return True
        p = smpl.PARENTS[p]
    return False


def test_ik_reproduces_real_smpl_motion_with_smpl_fk(rpgkit_data):
    joints, z, off = _asap_joints(rpgkit_data)
    res = solve_ik(joints, np.ones(joints.shape[:2]), off)
    assert res.residual_m.max() < 1e-3
    again = smpl.smpl_fk(res.poses.reshape(-1, 72), res.trans, off)
    np.testing.assert_allclose(again, res.joints, atol=1e-9)
    # knees bend about their hinge: the local knee rotation is mostly about SMPL's x axis
    knee = res.poses[:, J["left_knee"]]
    big = np.linalg.norm(knee, axis=1) > 0.3
    assert np.mean(np.abs(knee[big, 0]) / np.linalg.norm(knee[big], axis=1)) > 0.85


def test_ik_keeps_bone_lengths_when_targets_are_noisy(rpgkit_data):
    joints, z, off = _asap_joints(rpgkit_data)
    noise = np.random.default_rng(0).normal(scale=0.02, size=joints.shape)
    noisy = joints + noise
    res = solve_ik(noisy, np.ones(joints.shape[:2]), off)
    bone = np.linalg.norm(res.joints[:, 1:] - res.joints[:, smpl.PARENTS[1:]], axis=-1)
    np.testing.assert_allclose(bone, np.broadcast_to(np.linalg.norm(off[1:], axis=1), bone.shape), rtol=1e-9)
    # the skeleton constraint removes part of the noise
    assert np.mean(np.linalg.norm(res.joints - joints, axis=-1)) < 0.8 * np.mean(np.linalg.norm(noise, axis=-1))


def test_gravity_and_floor_from_a_tilted_camera(rpgkit_data):
    joints, z, off = _asap_joints(rpgkit_data, "side_jump_level1")
    joints = joints - [0.0, 0.0, sole_heights(joints, off).min()]
    cam = PinholeCamera.default_for(1280, 720)
    R, eye = camera_looking_at(np.median(joints[:, 0], axis=0), 4.0, 2.0)  # looks down ~12 deg
    tr = synthetic_track(joints, 30.0, cam, R, eye, (1280, 720))
    p_cam = (joints - eye) @ R.T
    g = estimate_grounding(p_cam, 30.0, off)
    up_true = R @ [0.0, 0.0, 1.0]
    up_est = g.rotation[2]
    assert g.up_source in ("ground plane", "step line")
    assert np.degrees(np.arccos(np.clip(up_est @ up_true, -1, 1))) < 6.0
    standing = image_contacts(tr.image_xy, 30.0)
    assert standing.any(axis=1).mean() > 0.3


def test_pinning_keeps_a_jump_in_the_air(rpgkit_data):
    joints, z, off = _asap_joints(rpgkit_data, "CR7_level1")
    joints = joints - [0.0, 0.0, sole_heights(joints, off).min()]
    soles = sole_heights(joints, off)
    standing = soles < 0.05  # ground-truth contacts
    wobble = np.zeros_like(joints)
    wobble[..., 2] += 0.05 * np.sin(np.arange(len(joints)) / 5.0)[:, None]  # a depth-noise-like drift
    c = pin_feet(joints + wobble, off, 30.0, standing)
    out = joints + wobble + c.shift[:, None]
    s_out = sole_heights(out, off)
    assert np.abs(s_out[c.contact]).mean() < 0.015
    flight = ~standing.any(axis=1)
    assert flight.any()
    assert out[flight, 0, 2].max() - np.median(out[~flight, 0, 2]) > 0.3  # the jump still goes up
