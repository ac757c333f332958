"""rpgkit.sim: batched stepping, state get/set, contact forces, per-world randomization."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rpgkit.errors import RpgkitError
from rpgkit.robot import load_robot
from rpgkit.sim import MASS_RANDOMIZED_LINKS, DomainRandConfig, MujocoCpuSim


@pytest.fixture(scope="module")
def hold_robot():
    return load_robot("g1_23dof", gains="hold", self_collision=True)


def test_standing_batch_matches_single_world_mj_step(hold_robot):
    sim = MujocoCpuSim(hold_robot, 3, num_threads=2)
    targets = np.tile(hold_robot.default_joint_pos, (3, 1))
    for _ in range(50):  # 1 s
        sim.step(targets)
    # The same second with plain mj_step on the training model.
    m, L = sim.nominal, sim.layout
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[L.actuator] = hold_robot.default_joint_pos
    mujoco.mj_step(m, d, nstep=200)
    np.testing.assert_allclose(sim.root_pos, np.tile(d.qpos[:3], (3, 1)), atol=1e-9)
    np.testing.assert_allclose(sim.joint_pos[0], d.qpos[L.joint_qpos - 1], atol=1e-9)
    assert 0.7 < sim.root_pos[0, 2] < 0.82
    # Both feet carry the robot's weight; vertical ground reaction is positive.
    weight = m.body_mass.sum() * 9.81
    assert sim.foot_contact.all()
    np.testing.assert_allclose(sim.foot_force[:, :, 2].sum(1), weight, rtol=0.05)
    assert not sim.collision.any()
    # Tracked-point sensors agree with the model's kinematics.
    np.testing.assert_allclose(sim.body_pos[0, 0], d.site_xpos[hold_robot.mj_indices(m).track_site[0]], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(sim.body_quat, axis=-1), 1.0, atol=1e-9)


def test_set_state_of_chosen_worlds_only(hold_robot):
    sim = MujocoCpuSim(hold_robot, 4, num_threads=1)
    before = sim.state.copy()
    jp = np.tile(hold_robot.default_joint_pos, (2, 1)) + 0.1
    quat = np.array([[0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]])  # a yaw of pi, identity
    sim.set_state(
        np.array([1, 3]),
        np.array([[1.0, 2.0, 0.9], [0.0, 0.0, 0.85]]),
        quat,
        np.zeros((2, 3)),
        np.array([[0.0, 0.0, 0.5], [0, 0, 0]]),
        jp,
        np.zeros((2, 23)),
    )
    np.testing.assert_array_equal(sim.state[[0, 2]], before[[0, 2]])
    np.testing.assert_allclose(sim.root_pos[1], [1.0, 2.0, 0.9])
    np.testing.assert_allclose(sim.joint_pos[[1, 3]], jp)
    np.testing.assert_allclose(sim.root_ang_vel[1], [0, 0, 0.5])
    assert sim.body_pos[1, 0, 0] == pytest.approx(1.0)  # sensors recomputed for the moved world
    sim.push(np.array([2]), np.array([[0.3, 0.0, 0.0]]))
    assert sim.root_lin_vel[2, 0] == pytest.approx(0.3)


def test_randomization_writes_per_world_models(hold_robot):
    cfg = DomainRandConfig(ctrl_delay_substeps=(0, 2))
    sim = MujocoCpuSim(hold_robot, 64, num_threads=1, randomization=cfg, seed=3)
    p = sim.params
    assert p.mass_scale.shape == (64, len(MASS_RANDOMIZED_LINKS)) == (64, 22)
    assert (p.mass_scale >= 0.9).all() and (p.mass_scale <= 1.1).all() and p.mass_scale.std() > 0.03
    assert (np.abs(p.com_offset) <= [0.05, 0.05, 0.01]).all()
    assert set(np.unique(p.ctrl_delay)) == {0, 1, 2}
    pelvis = mujoco.mj_name2id(sim.nominal, mujoco.mjtObj.mjOBJ_BODY, "pelvis")
    masses = np.array([m.body_mass[pelvis] for m in sim.models])
    np.testing.assert_allclose(masses, sim.nominal.body_mass[pelvis] * p.mass_scale[:, 0])
    act = sim.layout.actuator[3]
    np.testing.assert_allclose([m.actuator_gainprm[act, 0] for m in sim.models], hold_robot.kp[3] * p.kp_scale[:, 3])
    foot_geom = sim.layout.foot_geoms[0, 0]
    np.testing.assert_allclose([m.geom_friction[foot_geom, 0] for m in sim.models], p.friction)
    assert sim.nominal.body_mass[pelvis] == hold_robot.mj_model.body_mass[pelvis]  # nominal untouched


def test_control_delay_holds_previous_targets(hold_robot):
    """A world with delay d applies the old targets for d physics steps: it lags a world without delay."""
    cfg = DomainRandConfig(
        link_mass_scale=(1, 1),
        base_com_offset=(0, 0, 0),
        friction=(1, 1),
        kp_scale=(1, 1),
        kd_scale=(1, 1),
        ctrl_delay_substeps=(0, 0),
    )
    sim = MujocoCpuSim(hold_robot, 2, num_threads=1, randomization=cfg)
    sim.params.ctrl_delay[:] = [0, 3]
    targets = np.tile(hold_robot.default_joint_pos, (2, 1))
    targets[:, 18] += 0.5  # left elbow
    sim.step(targets)
    moved = sim.joint_pos[:, 18] - hold_robot.default_joint_pos[18]
    assert moved[0] > moved[1] > 0


def test_bad_inputs_raise_clear_errors(hold_robot):
    sim = MujocoCpuSim(hold_robot, 2, num_threads=1)
    with pytest.raises(RpgkitError, match=r"joint_targets must be \(2, 23\)"):
        sim.step(np.zeros((3, 23)))
    with pytest.raises(RpgkitError, match="actuator='position'"):
        MujocoCpuSim(load_robot("g1_23dof", actuator="motor"), 2)


def test_get_state_round_trip_and_reset(hold_robot):
    sim = MujocoCpuSim(hold_robot, 3, num_threads=1)
    targets = np.tile(hold_robot.default_joint_pos, (3, 1))
    targets[:, 15] += 0.3
    for _ in range(5):
        sim.step(targets)
    saved = sim.get_state([0, 2])
    after = sim.state[[0, 2]].copy()
    sim.reset([0, 2])
    np.testing.assert_allclose(sim.joint_pos[[0, 2]], np.tile(hold_robot.default_joint_pos, (2, 1)))
    assert np.abs(sim.joint_vel[[0, 2]]).max() == 0
    sim.set_state([0, 2], **saved)
    np.testing.assert_allclose(sim.state[[0, 2], 1:60], after[:, 1:60], atol=1e-12)
