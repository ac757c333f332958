"""Retargeter pieces on synthetic inputs: contacts, scaling, IK (reach, limits, collisions), metrics."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from rpgkit.motionlib.schema import RobotMotion
from rpgkit.retarget import REPORT_KEYS, RetargetConfig, quality_report
from rpgkit.retarget.contacts import clean_mask, detect_contacts, pin_stance_feet, runs
from rpgkit.retarget.correspondence import KEYPOINT_NAMES, G1Proportions, build_targets
from rpgkit.retarget.ik import G1FrameIK
from rpgkit.retarget.metrics import trajectory_geometry
from rpgkit.retarget.pipeline import stance_weights


@pytest.fixture(scope="module")
def ik():
    return G1FrameIK(RetargetConfig())


@pytest.fixture(scope="module")
def g1p(ik):
    return G1Proportions.of(ik.model)


def test_runs_and_clean_mask():
    m = np.array([0, 1, 1, 0, 1, 1, 1, 1, 0, 0, 1], dtype=bool)
    assert runs(m) == [(1, 3), (4, 8), (10, 11)]
    cleaned = clean_mask(m, 2)
    # the 1-frame gap at 3 is filled, the 2-frame gap kept, the lone frame at the end dropped
    np.testing.assert_array_equal(cleaned, [0, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0])


def _walk(T=60, fps=30.0):
    """Left foot planted, right foot lifted 20 cm and swung forward in frames 20-39."""
    t = np.arange(T)
    j = {}
    swing = (t >= 20) & (t < 40)
    phase = np.clip((t - 20) / 19, 0, 1)
    for side, y in (("left", 0.1), ("right", -0.1)):
        ankle = np.tile([0.0, y, 0.08], (T, 1))
        if side == "right":
            ankle[:, 0] = 0.4 * phase
            ankle[swing, 2] += 0.2 * np.sin(np.pi * phase[swing])
        j[f"{side}_ankle"] = ankle
        j[f"{side}_foot"] = ankle + [0.12, 0, -0.05]
        hip = np.tile([0.0, y, 0.9], (T, 1))
        # knee from two-link geometry (thigh = shank = 0.42 m), bending forward
        mid = 0.5 * (hip + ankle)
        half = 0.5 * np.linalg.norm(hip - ankle, axis=1, keepdims=True)
        along = (hip - ankle) / (2 * half)
        fwd = np.cross([0.0, 1.0, 0.0], along)
        j[f"{side}_knee"] = mid + fwd * np.sqrt(np.maximum(0.42 ** 2 - half ** 2, 0.0))
        j[f"{side}_hip"] = hip
        j[f"{side}_shoulder"] = np.tile([0.0, 1.8 * y, 1.4], (T, 1))
        j[f"{side}_elbow"] = j[f"{side}_shoulder"] + [0, 0, -0.28]
        j[f"{side}_wrist"] = j[f"{side}_elbow"] + [0.25, 0, 0]
    j["pelvis"] = np.tile([0.0, 0.0, 0.95], (T, 1))
    j["head"] = np.tile([0.0, 0.0, 1.65], (T, 1))
    return j, swing, fps


def test_detect_contacts_on_a_step():
    j, swing, fps = _walk()
    c = detect_contacts(j, fps)
    assert c[:, 0].all()  # the planted foot never leaves
    assert not c[swing, 1][2:-2].any() and c[:15, 1].all() and c[45:, 1].all()


def test_targets_have_g1_proportions_whatever_the_subject_size(g1p):
    j, _, _ = _walk()
    big = {k: v * 1.3 for k, v in j.items()}
    a, b = build_targets(j, g1p), build_targets(big, g1p)
    np.testing.assert_allclose(a.pos, b.pos, atol=1e-9)  # the leg-length ratio absorbs the size
    k = KEYPOINT_NAMES.index
    for parent, child, length in (("left_hip_roll_link", "left_knee_link", g1p.thigh),
                                  ("left_knee_link", "left_ankle_roll_link", g1p.shank),
                                  ("left_elbow_link", "left_hand_link", g1p.forearm),
                                  ("left_shoulder_roll_link", "left_elbow_link", g1p.upper_arm)):
        np.testing.assert_allclose(np.linalg.norm(a.pos[:, k(child)] - a.pos[:, k(parent)], axis=1), length)
    # standing human -> standing G1: ankle target at the flat-foot height
    np.testing.assert_allclose(a.pos[0, k("left_ankle_roll_link"), 2], g1p.ankle_height, atol=0.01)


def test_stance_pin_freezes_feet_and_swing_has_no_jump(g1p):
    j, swing, fps = _walk()
    tg = build_targets(j, g1p)
    c = detect_contacts(j, fps)
    noisy = tg.pos + np.random.default_rng(0).normal(scale=0.005, size=tg.pos.shape)
    pinned = pin_stance_feet(noisy, c, g1p)
    ka = KEYPOINT_NAMES.index("left_ankle_roll_link")
    assert np.ptp(pinned[:, ka, :2], axis=0).max() < 1e-12  # no skating of the planted foot
    np.testing.assert_allclose(pinned[:, ka, 2], g1p.ankle_height)
    kr = KEYPOINT_NAMES.index("right_ankle_roll_link")
    assert np.linalg.norm(np.diff(pinned[:, kr], axis=0), axis=1).max() < 0.08  # 0.4 m step in 20 frames
    assert pinned[swing, kr, 2].max() > g1p.ankle_height + 0.1  # the swing still lifts


def test_stance_weights_ramp():
    c = np.zeros((10, 2), dtype=bool)
    c[2:9, 0] = True
    w = stance_weights(c, 3)
    np.testing.assert_allclose(w[:, 0], [0, 0, 1 / 3, 2 / 3, 1, 1, 1, 2 / 3, 1 / 3, 0])
    assert not w[:, 1].any()


def _robot_keypoints(ik, qpos):
    from rpgkit.retarget.correspondence import keypoint_world

    d = mujoco.MjData(ik.model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(ik.model, d)
    return np.array([keypoint_world(ik.model, d, k) for k in KEYPOINT_NAMES]), d


def test_ik_reaches_a_reachable_pose(ik):
    rng = np.random.default_rng(3)
    q = ik.q_default + rng.uniform(-0.3, 0.3, ik.q_default.size)
    q = np.clip(q, ik.lower, ik.upper)
    qpos = np.zeros(ik.model.nq)
    qpos[:3], qpos[3], qpos[ik.qpos_idx] = [0.1, -0.2, 0.9], 1.0, q
    targets, d = _robot_keypoints(ik, qpos)
    pelvis_R = d.xmat[ik.pelvis_body].reshape(3, 3).copy()
    torso_R = d.xmat[ik.torso_body].reshape(3, 3).copy()
    ik.reset(np.array([0.0, 0.0, 0.8]), np.eye(3))
    out = ik.solve(targets, pelvis_R, torso_R, np.zeros(2), None, 1 / 30, 200)
    reached, _ = _robot_keypoints(ik, out)
    err = np.linalg.norm(reached - targets, axis=1)
    assert err.mean() < 0.004 and err.max() < 0.015  # posture regularization costs a few mm


def test_ik_respects_limits_speed_and_self_collision(ik):
    ik.reset(np.array([0.0, 0.0, 0.78]), np.eye(3))
    start, _ = _robot_keypoints(ik, ik.qpos)
    bad = start.copy()
    k = KEYPOINT_NAMES.index
    bad[k("left_hand_link")] = start[k("right_hip_roll_link")] + [0.0, 0.0, 0.1]  # through the torso
    bad[k("right_elbow_link")] += [0.0, 0.0, 2.0]  # out of reach
    q0 = ik.qpos[ik.qpos_idx].copy()
    out = ik.solve(bad, np.eye(3), np.eye(3), np.ones(2), q0, 1 / 30, 30)
    q = out[ik.qpos_idx]
    assert np.all(q >= ik.lower - 1e-6) and np.all(q <= ik.upper + 1e-6)
    assert np.all(np.abs(q - q0) <= ik.vmax / 30 + 1e-6)
    d = mujoco.MjData(ik.model)
    d.qpos[:] = out
    mujoco.mj_kinematics(ik.model, d)
    mujoco.mj_collision(ik.model, d)
    floor = ik.model.geom("floor").id
    dists = [c.dist for c in d.contact[: d.ncon] if floor not in c.geom]
    assert min(dists, default=1.0) > -1e-3  # arm stopped at the torso/pelvis capsules
    # ... and the hand did move towards the target (the QP did not just freeze)
    reached, _ = _robot_keypoints(ik, out)
    assert np.linalg.norm(reached[k("left_hand_link")] - bad[k("left_hand_link")]) < \
        np.linalg.norm(start[k("left_hand_link")] - bad[k("left_hand_link")]) - 0.05


def _standing_motion(T=20):
    from rpgkit.robot import default_qpos, load_robot

    robot = load_robot("g1_23dof")
    q0 = default_qpos(robot)
    root = np.tile(q0[:3], (T, 1))
    return RobotMotion(fps=30.0, robot="g1_23dof", joint_names=robot.joint_names,
                       joint_pos=np.tile(q0[7:], (T, 1)), root_pos=root, root_quat=np.tile([1.0, 0, 0, 0], (T, 1)))


def test_quality_report_detects_each_artifact():
    m = _standing_motion()
    sole = trajectory_geometry(m)["sole"]
    # put the soles exactly on the floor
    m = replace(m, root_pos=m.root_pos - [0, 0, sole.min()])
    contact = np.ones((m.num_frames, 2), dtype=bool)
    clean = quality_report(m, contact=contact)
    assert tuple(clean) == REPORT_KEYS
    assert clean["foot_slide_frac"] == 0 and clean["penetration_frac"] == 0 and clean["float_frac"] == 0
    assert clean["joint_limit_violations"] == 0 and clean["self_collision_frames"] == 0
    assert clean["max_joint_vel"] == 0 and clean["pos_err_mean_mm"] is None and clean["fps_processed"] is None
    T = m.num_frames
    slide = replace(m, root_pos=m.root_pos + np.outer(np.arange(T) * 0.02, [1, 0, 0]))
    assert quality_report(slide, contact=contact)["foot_slide_frac"] == 1.0
    sunk = replace(m, root_pos=m.root_pos - [0, 0, 0.03])
    r = quality_report(sunk, contact=contact)
    assert r["penetration_frac"] == 1.0 and 29 < r["penetration_max_mm"] < 31
    high = replace(m, root_pos=m.root_pos + [0, 0, 0.05])
    assert quality_report(high, contact=contact)["float_frac"] == 1.0
    q = m.joint_pos.copy()
    q[3, 3] = 5.0  # knee far past its limit, one frame
    r = quality_report(replace(m, joint_pos=q), contact=contact)
    assert r["joint_limit_violations"] == 1 and r["max_joint_vel"] > 100
    # arms folded into the torso: self-collision
    from rpgkit.robot import load_robot

    names = load_robot("g1_23dof").joint_names
    q = m.joint_pos.copy()
    q[:, names.index("left_shoulder_roll_joint")] = -1.2
    q[:, names.index("left_elbow_joint")] = 1.5
    q[:, names.index("left_shoulder_pitch_joint")] = -0.3
    assert quality_report(replace(m, joint_pos=q), contact=contact)["self_collision_frames"] > 0


def test_mink_solver_tracks_like_the_qp_solver():
    """The same problem through mink (cross-check): similar keypoint error, feet as well pinned."""
    from rpgkit.human import HumanClip
    from rpgkit.retarget import retarget_clip

    j, _, fps = _walk(T=40)
    names = tuple(j)
    clip = HumanClip(fps=fps, joint_names=names, joints=np.stack([j[n] for n in names], axis=1))
    qp = retarget_clip(clip, RetargetConfig()).report
    mk = retarget_clip(clip, RetargetConfig(solver="mink")).report
    assert abs(qp["pos_err_mean_mm"] - mk["pos_err_mean_mm"]) < 2 and qp["pos_err_mean_mm"] < 6
    assert qp["foot_slide_frac"] == 0 and mk["foot_slide_frac"] <= 0.05
    assert qp["joint_limit_violations"] == mk["joint_limit_violations"] == 0
    with pytest.raises(Exception, match="valid solvers"):
        RetargetConfig(solver="pinocchio")


def test_skeleton_without_toes_gets_flat_feet_facing_the_pelvis(g1p):
    j, _, _ = _walk()
    j = {k: v for k, v in j.items() if not k.endswith("_foot")}
    tg = build_targets(j, g1p)
    assert not tg.has_toes
    k = KEYPOINT_NAMES.index
    foot = tg.pos[:, k("left_toe")] - tg.pos[:, k("left_ankle_roll_link")]
    np.testing.assert_allclose(np.linalg.norm(foot, axis=1), g1p.foot)
    np.testing.assert_allclose(np.arctan2(-foot[:, 2], np.linalg.norm(foot[:, :2], axis=1)), g1p.foot_pitch)
    assert (foot[:, 0] > 0.1).all()  # the walker faces +x
