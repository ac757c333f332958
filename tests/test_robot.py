import mujoco
import numpy as np
import pytest

from rpgkit.errors import RpgkitError
from rpgkit.robot import default_qpos, g1, load_robot
from rpgkit.robot.kinematics import forward_kinematics


def test_joint_order_matches_asap_pbhc():
    assert len(g1.JOINT_NAMES_23) == 23 and len(g1.JOINT_NAMES_29) == 29
    assert g1.JOINT_NAMES_23[0] == "left_hip_pitch_joint"
    assert g1.JOINT_NAMES_23[12:15] == ("waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint")
    assert g1.JOINT_NAMES_23[22] == "right_elbow_joint"
    # PBHC dof_idx_23_to_29 drops 29-DOF indices 19-21 and 26-28 (the wrists).
    assert g1.DOF_IDX_23_TO_29 == (*range(19), 22, 23, 24, 25)
    assert len(g1.TRACKED_POINT_NAMES) == 27


def test_upper_lower_split(robot23):
    assert robot23.lower_body_joint_ids.tolist() == list(range(15))
    assert robot23.upper_body_joint_ids.tolist() == list(range(15, 23))


def test_gain_presets(robot23):
    asap = load_robot("g1_23dof", gains="asap")
    pbhc = load_robot("g1_23dof", gains="pbhc")
    k = asap.joint_index("left_knee_joint")
    assert asap.kp[k] == 200 and asap.kd[k] == 5.0
    assert pbhc.kp[k] == 150 and pbhc.kd[k] == 4.0
    a = asap.joint_index("left_ankle_roll_joint")
    assert asap.kp[a] == 20 and asap.kd[a] == 0.1
    assert asap.effort_limit[k] == 139 and asap.effort_limit[a] == 50


def test_bad_variant_lists_valid_ones():
    with pytest.raises(RpgkitError, match=r"valid variants: \['g1_23dof', 'g1_29dof'\]"):
        load_robot("g1_27dof")
    with pytest.raises(RpgkitError, match="valid presets"):
        load_robot("g1_23dof", gains="fast")


@pytest.mark.parametrize("variant,nu", [("g1_23dof", 23), ("g1_29dof", 29)])
def test_model_structure(variant, nu):
    robot = load_robot(variant)
    m = robot.mj_model
    assert m.nu == nu and m.nv == nu + 6 and m.nq == nu + 7
    idx = robot.mj_indices()
    assert (idx.body > 0).all() and (idx.track_site >= 0).all() and (idx.foot_geoms >= 0).all()
    # Meshes are visual only: every colliding geom is a primitive.
    colliding = [i for i in range(m.ngeom) if m.geom_contype[i] or m.geom_conaffinity[i]]
    assert all(m.geom_type[i] != mujoco.mjtGeom.mjGEOM_MESH for i in colliding)
    assert {m.sensor(i).name for i in range(m.nsensor)} >= {"pelvis_gyro", "torso_gyro", "torso_accelerometer"}
    np.testing.assert_allclose(m.dof_armature[idx.qvel], robot.armature)
    np.testing.assert_allclose(m.actuator_forcerange[idx.actuator, 1], robot.effort_limit)
    assert 30 < m.body_mass.sum() < 40  # the G1 weighs about 35 kg


@pytest.mark.parametrize("variant", ["g1_23dof", "g1_29dof"])
def test_mujoco_and_pinocchio_fk_agree(variant):
    robot = load_robot(variant)
    pin_g1 = robot.pin_model
    rng = np.random.default_rng(0)
    T = 25
    root_pos = rng.normal(size=(T, 3))
    quat = rng.normal(size=(T, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    q = rng.uniform(robot.joint_lower, robot.joint_upper, size=(T, robot.num_joints))
    pos, _ = forward_kinematics(robot, root_pos, quat, q)
    for t in range(T):
        qpos = np.concatenate([root_pos[t], quat[t], q[t]])
        ref = pin_g1.tracked_point_positions(pin_g1.q_from_mujoco(qpos), robot.tracked_point_names)
        np.testing.assert_allclose(pos[t], ref, atol=1e-6)


def test_extended_points_offsets(robot23):
    qpos = default_qpos(robot23)
    pos, quat = forward_kinematics(robot23, qpos[None, :3], qpos[None, 3:7], qpos[None, 7:])
    names = robot23.tracked_point_names
    head, torso = pos[0, names.index("head_link")], pos[0, names.index("torso_link")]
    np.testing.assert_allclose(head - torso, [0, 0, 0.42], atol=1e-9)  # torso is upright at default
    hand, elbow = pos[0, names.index("left_hand_link")], pos[0, names.index("left_elbow_link")]
    assert abs(np.linalg.norm(hand - elbow) - 0.25) < 1e-9


def test_pd_hold_stands_10s_without_warnings():
    robot = load_robot("g1_23dof", gains="hold")
    m = robot.mj_model
    d = mujoco.MjData(m)
    idx = robot.mj_indices()
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[idx.actuator] = robot.default_joint_pos
    mujoco.mj_step(m, d, nstep=int(10.0 / m.opt.timestep))
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]
    assert 0.70 < d.qpos[2] < 0.82  # pelvis still at standing height
    up = np.array([1 - 2 * (d.qpos[4] ** 2 + d.qpos[5] ** 2)])  # z component of the body z axis
    assert up[0] > 0.98
    assert np.abs(d.qpos[idx.qpos] - robot.default_joint_pos).max() < 0.1


def test_training_gains_fall_without_a_policy():
    """With ASAP's soft ankles and no policy the robot tips over: the hold test above is not trivial."""
    robot = load_robot("g1_23dof", gains="asap")
    m = robot.mj_model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[robot.mj_indices().actuator] = robot.default_joint_pos
    mujoco.mj_step(m, d, nstep=int(3.0 / m.opt.timestep))
    assert d.qpos[2] < 0.5
