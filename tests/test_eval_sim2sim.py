"""The sim2sim runner with the simple policies: falls are detected, a stiff hold stands, options act."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from rpgkit.errors import RpgkitError
from rpgkit.eval.sim2sim import Schedule, Sim2SimConfig, Sim2SimRunner
from rpgkit.motionlib import RobotMotion
from rpgkit.policy.interface import ReferenceHoldPolicy, SwitchingPolicy, ZeroActionPolicy
from rpgkit.robot import load_robot
from rpgkit.tracking.reference import ReferenceClip

FPS = 50.0


def _clip(name: str, joint_pos: np.ndarray, root_z: np.ndarray) -> ReferenceClip:
    robot = load_robot("g1_23dof")
    T = joint_pos.shape[0]
    root = np.zeros((T, 3))
    root[:, 2] = root_z
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    m = RobotMotion(FPS, "g1_23dof", robot.joint_names, joint_pos, root, quat, skill=name)
    return ReferenceClip(m.validate(), robot)


def standing_clip(seconds: float = 2.0) -> ReferenceClip:
    robot = load_robot("g1_23dof")
    T = int(seconds * FPS) + 1
    return _clip("stand", np.tile(robot.default_joint_pos, (T, 1)), np.full(T, 0.8))


def jump_clip() -> ReferenceClip:
    """Crouch, push off (pelvis up 0.25 m in 0.3 s), land: the ballistic part needs a policy."""
    robot = load_robot("g1_23dof")
    t = np.arange(int(2.0 * FPS) + 1) / FPS
    crouch = np.clip(np.sin(np.pi * t / 1.0), 0, None) * (t < 1.0)
    q = np.tile(robot.default_joint_pos, (t.size, 1))
    for side in ("left", "right"):
        q[:, robot.joint_index(f"{side}_hip_pitch_joint")] -= 0.6 * crouch
        q[:, robot.joint_index(f"{side}_knee_joint")] += 1.2 * crouch
        q[:, robot.joint_index(f"{side}_ankle_pitch_joint")] -= 0.6 * crouch
    air = np.exp(-(((t - 1.15) / 0.12) ** 2))
    return _clip("jump", q, 0.8 - 0.2 * crouch + 0.25 * air)


@pytest.fixture(scope="module")
def clips():
    return [standing_clip(), jump_clip()]


def test_zero_action_policy_falls_during_a_jump(clips):
    r = Sim2SimRunner(clips).run(ZeroActionPolicy(), Schedule((1,)))
    assert r.fell and r.fall_time is not None
    assert r.time[-1] < clips[1].duration  # stopped at the fall
    assert r.root_pos[-1, 2] < 0.5 or np.linalg.norm(r.arrays["root_quat"][-1, 1:3]) > 0.3


def test_pd_hold_policy_on_a_standing_clip_succeeds(clips):
    r = Sim2SimRunner(clips).run(ReferenceHoldPolicy(), Schedule((0,)))
    assert not r.fell
    assert r.num_steps == round(clips[0].duration / 0.02) + 1
    assert np.all(r.root_pos[:, 2] > 0.7)
    # It really tracks: joint error stays small against the (constant) reference.
    assert np.abs(r.joint_pos - r.ref_joint_pos).max() < 0.1


def test_runner_closes_its_own_pd_loop_with_effort_clipping(clips):
    runner = Sim2SimRunner(clips, Sim2SimConfig(sim_dt=0.002))
    assert runner.model.opt.timestep == pytest.approx(0.002)
    assert runner.robot.config.actuator == "motor"
    r = runner.run(ZeroActionPolicy(), Schedule((1,)), stop_on_fall=False)
    limit = runner.robot.effort_limit
    assert np.all(np.abs(r.torque) <= limit + 1e-9)
    assert r.num_steps == round(clips[1].duration / 0.02) + 1  # kept going after the fall
    with pytest.raises(RpgkitError, match="valid IMU body names.*torso_link"):
        Sim2SimRunner(clips, Sim2SimConfig(imu_body="chest"))
    with pytest.raises(RpgkitError, match="multiple of sim_dt"):
        Sim2SimRunner(clips, Sim2SimConfig(sim_dt=0.003)).run(ZeroActionPolicy())


class _CountingHold(ReferenceHoldPolicy):
    def __init__(self):
        super().__init__()
        self.resets = 0
        self.inputs = []

    def reset(self):
        self.resets += 1

    def act(self, inp):
        self.inputs.append(inp)
        return super().act(inp)


def test_schedule_switches_restart_the_reference_clock(clips):
    experts = [_CountingHold(), _CountingHold()]
    r = Sim2SimRunner(clips).run(SwitchingPolicy(experts), Schedule((0, 0), (1.0,)))  # a -> a
    assert not r.fell
    assert r.switch_steps == [50]
    assert r.ref_time[50] == pytest.approx(0.0) and r.ref_time[49] == pytest.approx(0.98)
    assert r.time[-1] == pytest.approx(1.0 + clips[0].duration)
    assert experts[0].resets == 2 and experts[1].resets == 0  # cold start at t = 0 and at the switch
    assert [i.segment for i in experts[0].inputs[48:52]] == [0, 0, 1, 1]
    r = Sim2SimRunner(clips).run(SwitchingPolicy(experts), Schedule((0, 1), (0.5,)))
    assert r.skill[24] == 0 and r.skill[25] == 1 and experts[1].resets == 1
    with pytest.raises(RpgkitError, match="switch times"):
        Schedule((0, 1), (1.0, 2.0))


def test_perturbations_change_the_rollout(clips):
    seen = _CountingHold()
    r = Sim2SimRunner(clips, Sim2SimConfig(obs_noise=1.0, seed=1)).run(seen, Schedule((0,)))
    # The policy sees noisy joint velocities (half-width 1 rad/s); the recorded state is the true one.
    dv = np.array([i.joint_vel for i in seen.inputs]) - r.joint_vel
    assert 0.3 < np.abs(dv).mean() < 0.7 and np.abs(dv).max() <= 1.0
    # A 40 ms delay (two control steps) makes the knee lag the crouching reference.
    knee = load_robot("g1_23dof").joint_index("left_knee_joint")
    delayed = Sim2SimRunner(clips, Sim2SimConfig(control_delay=0.04)).run(ReferenceHoldPolicy(), Schedule((1,)))
    plain = Sim2SimRunner(clips).run(ReferenceHoldPolicy(), Schedule((1,)))
    assert np.all(delayed.joint_pos[3:20, knee] < plain.joint_pos[3:20, knee] - 1e-3)
    slippery = Sim2SimRunner(clips, Sim2SimConfig(friction=0.1))
    assert slippery.model.geom_friction[slippery.idx.foot_geoms[0, 0], 0] == pytest.approx(0.1)


def test_config_from_yaml_with_overrides(tmp_path):
    path = tmp_path / "sim.yaml"
    path.write_text("sim_dt: 0.002\nfriction: 0.5\nimu_body: torso_link\n")
    cfg = Sim2SimConfig.from_yaml(path, friction=None, obs_noise=0.5)
    assert (cfg.sim_dt, cfg.friction, cfg.obs_noise, cfg.imu_body) == (0.002, 0.5, 0.5, "torso_link")
    path.write_text("sim_dt: 0.002\nfrction: 0.5\n")
    with pytest.raises(RpgkitError, match=r"unknown sim2sim fields \['frction'\].*friction"):
        Sim2SimConfig.from_yaml(path)


def test_grounding_puts_the_asap_jump_clip_on_the_floor(rpgkit_data):
    """The one grounding rule (``rpgkit.motionlib.ground``) that training and the evaluator share."""
    from rpgkit.motionlib.ground import grounded
    from rpgkit.tracking.reference import load_reference

    clip = "0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl"
    m = load_reference(rpgkit_data / "asap/g1" / clip)
    g = grounded(m)
    assert g.meta["ground_offset_m"] == pytest.approx(-0.068, abs=0.002)  # the jump clip floats 6.8 cm
    np.testing.assert_allclose(g.root_pos, m.root_pos + [0.0, 0.0, g.meta["ground_offset_m"]])


def test_perturb_preset_draws_are_seeded_and_in_range():
    from rpgkit.eval.perturb import PerturbConfig

    cfg = PerturbConfig()
    a, b, c = cfg.sample(3, 8.0), cfg.sample(3, 8.0), cfg.sample(4, 8.0)
    assert a.friction == b.friction and np.array_equal(a.mass_scale, b.mass_scale) and a.pushes == b.pushes
    assert a.friction != c.friction
    for p in (a, c):
        assert 0.5 <= p.friction <= 1.25 and p.mass_scale.shape == (22,)
        assert np.all((p.mass_scale >= 0.9) & (p.mass_scale <= 1.1))
        assert np.all(np.abs(p.com_offset) <= [0.05, 0.05, 0.01])
        times = [t for t, _, _ in p.pushes]
        assert 2 <= len(times) <= 8 and times[-1] < 8.0  # one push every 1-3 s
        assert np.all(np.diff([0.0, *times]) >= 1.0 - 1e-9) and np.all(np.diff([0.0, *times]) <= 3.0 + 1e-9)
        assert max(max(abs(vx), abs(vy)) for _, vx, vy in p.pushes) <= 0.3
        assert (p.obs_noise, p.control_delay) == (1.0, 0.02)
    with pytest.raises(RpgkitError, match="push_interval"):
        PerturbConfig(push_interval=(0.0, 1.0))


def test_a_perturbation_changes_the_model_and_pushes_the_robot(clips):
    from rpgkit.eval.perturb import Perturbation

    p = Perturbation(0.6, np.full(22, 1.1), np.array([0.05, 0.0, 0.0]), ((0.5, 0.3, -0.3),), 0.0, 0.0)
    runner = Sim2SimRunner(clips, p.sim_config(Sim2SimConfig()))
    unpushed = Sim2SimRunner(clips, p.sim_config(Sim2SimConfig())).run(
        ReferenceHoldPolicy(), Schedule((0,)), perturbation=dataclasses.replace(p, pushes=()))
    pushed = runner.run(ReferenceHoldPolicy(), Schedule((0,)), perturbation=p)
    torso = mujoco.mj_name2id(runner.model, mujoco.mjtObj.mjOBJ_BODY, "torso_link")
    base = runner.robot.mj_model
    assert runner.model.body_mass[torso] == pytest.approx(1.1 * base.body_mass[torso])
    assert runner.model.body_ipos[torso, 0] == pytest.approx(base.body_ipos[torso, 0] + 0.05)
    assert runner.model.geom_friction[runner.idx.foot_geoms[0, 0], 0] == pytest.approx(0.6)
    k = 26  # the control step after the push at 0.5 s
    np.testing.assert_allclose(pushed.root_lin_vel_w[k, :2] - unpushed.root_lin_vel_w[k, :2], [0.3, -0.3], atol=0.1)
    np.testing.assert_allclose(pushed.root_lin_vel_w[:25], unpushed.root_lin_vel_w[:25], atol=1e-9)  # none before
    nominal = Sim2SimRunner(clips).run(ReferenceHoldPolicy(), Schedule((0,)))
    assert np.abs(unpushed.root_lin_vel_w[:50] - nominal.root_lin_vel_w[:50]).max() > 0.02  # heavier, shifted torso


def test_position_plant_is_the_same_pd_integrated_by_mujoco(clips):
    """The training plant (MuJoCo position actuators, implicit damping) against the explicit PD loop:
    the same controller, so the same motion within discretization error; gains are the policy's."""
    policy = ReferenceHoldPolicy()
    explicit = Sim2SimRunner(clips).run(policy, Schedule((1,)), stop_on_fall=False)
    runner = Sim2SimRunner(clips, Sim2SimConfig(plant="position"))  # 1 kHz, as the explicit loop
    assert runner.robot.config.actuator == "position"
    implicit = runner.run(policy, Schedule((1,)), stop_on_fall=False)
    act = runner.idx.actuator
    np.testing.assert_allclose(runner.model.actuator_gainprm[act, 0], policy.control.kp)
    np.testing.assert_allclose(-runner.model.actuator_biasprm[act, 2], policy.control.kd)
    assert implicit.num_steps == explicit.num_steps
    assert np.abs(implicit.root_pos[:, 2] - explicit.root_pos[:, 2]).max() < 0.03
    assert np.abs(implicit.joint_pos - explicit.joint_pos).max() < 0.15
    assert np.all(np.abs(implicit.torque) <= runner.robot.effort_limit + 1e-6)
    # Not the same integrator: the two differ somewhere (the comparison above is not of one plant twice).
    assert np.abs(implicit.joint_pos - explicit.joint_pos).max() > 1e-4
    with pytest.raises(RpgkitError, match="unknown plant 'torque'.*'pd', 'position'"):
        Sim2SimConfig(plant="torque")
