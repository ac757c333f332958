"""Locomotion slot: ASAP decoupled-locomotion adapter (layout + walking in MuJoCo), rpgkit ONNX loco."""

from __future__ import annotations

import numpy as np
import pytest

from rpgkit.deploy.driver import SimConfig
from rpgkit.errors import RpgkitError
from rpgkit.policy.interface import PolicyInput
from rpgkit.policy.locomotion import AsapDecLocoPolicy, OnnxLocomotionPolicy, load_locomotion

# Offsets of the per-frame terms in the 500-value observation (alphabetical, history after dof_vel).
OFF = {
    "actions": 0,
    "base_ang_vel": 12,
    "command_ang_vel": 15,
    "command_base_height": 16,
    "command_lin_vel": 17,
    "command_stand": 19,
    "cos_phase": 20,
    "dof_pos": 21,
    "dof_vel": 50,
    "history": 79,
    "projected_gravity": 479,
    "ref_upper_dof_pos": 482,
    "sin_phase": 499,
}


def _inp(robot, **kw) -> PolicyInput:
    base = dict(
        time=0.0,
        skill=0,
        joint_pos=robot.default_joint_pos.copy(),
        joint_vel=np.zeros(23),
        root_pos=np.array([0, 0, 0.78]),
        root_quat=np.array([1.0, 0, 0, 0]),
        root_lin_vel_b=np.zeros(3),
        root_ang_vel_b=np.zeros(3),
        projected_gravity=np.array([0, 0, -1.0]),
        last_action=np.zeros(23),
    )
    base.update(kw)
    return PolicyInput(**base)


@pytest.fixture(scope="module")
def dec_loco_path(rpgkit_data):
    return rpgkit_data / "asap/policies/dec_loco_g1_29dof.onnx"


def test_dec_loco_observation_layout(dec_loco_path, robot23):
    pol = AsapDecLocoPolicy(dec_loco_path, robot23)
    pol.set_command((0.3, -0.1), 0.2)
    gyro = np.array([0.4, -0.8, 1.2])
    q = robot23.default_joint_pos.copy()
    q[22] += 0.5  # right elbow = 29-DOF index 25
    obs1 = pol.observation(_inp(robot23, root_ang_vel_b=gyro, joint_pos=q))
    assert obs1.shape == (500,)
    assert np.allclose(obs1[OFF["base_ang_vel"] :][:3], gyro * 0.25)
    assert np.allclose(obs1[OFF["command_lin_vel"] :][:2], [0.3, -0.1]) and obs1[OFF["command_stand"]] == 1.0
    assert obs1[OFF["command_base_height"]] == pytest.approx(1.56)
    assert obs1[OFF["dof_pos"] + 25] == pytest.approx(0.5) and obs1[OFF["dof_pos"] + 19] == 0.0  # wrist locked
    assert np.all(obs1[OFF["history"] : OFF["projected_gravity"]] == 0)  # no past frames yet
    obs2 = pol.observation(_inp(robot23))
    # history term base_ang_vel (after actions: 4*12 = 48 values) holds the previous frame first
    h = OFF["history"] + 4 * 12
    assert np.allclose(obs2[h : h + 3], gyro * 0.25) and np.all(obs2[h + 3 : h + 12] == 0)
    # gait phase advances only in walk mode
    assert obs2[OFF["sin_phase"]] == pytest.approx(np.sin(2 * np.pi * 0.02 / 0.8), abs=1e-6)
    pol.set_command((0.0, 0.0), 0.0)
    obs3 = pol.observation(_inp(robot23))
    assert obs3[OFF["command_stand"]] == 0 and obs3[OFF["sin_phase"]] == 0 and obs3[OFF["cos_phase"]] == 1


def test_dec_loco_rejects_other_onnx(rpgkit_data):
    with pytest.raises(RpgkitError, match="500 observations"):
        AsapDecLocoPolicy(rpgkit_data / "asap/policies/mimic_kick_level1.onnx")


def test_dec_loco_stands_and_walks_in_mujoco(dec_loco_path, robot23):
    loco = load_locomotion(str(dec_loco_path), robot23)
    assert isinstance(loco, AsapDecLocoPolicy)
    sim = SimConfig().world()
    sim.reset(loco.control.default_joint_pos)
    last = np.zeros(23)
    xs = []
    for step in range(400):  # 8 s: stand 3 s, then walk forward at 0.4 m/s
        loco.set_command((0.4, 0.0) if step >= 150 else (0.0, 0.0), 0.0)
        m = sim.measure()
        out = loco.act(
            _inp(
                robot23,
                joint_pos=m.joint_pos,
                joint_vel=m.joint_vel,
                root_quat=m.root_quat,
                root_ang_vel_b=m.root_ang_vel_b,
                projected_gravity=m.projected_gravity,
                last_action=last,
            )
        )
        last = out.action
        sim.step_pd(out.joint_target, loco.control.kp, loco.control.kd, 10)  # 0.02 s at 500 Hz
        assert not sim.fallen(), f"fell at {step * 0.02:.2f} s"
        xs.append(sim.measure().root_pos[0])
    assert abs(xs[149] - xs[0]) < 0.15  # standing: little drift
    assert xs[-1] - xs[149] > 0.8  # 5 s at 0.4 m/s commanded (ASAP's policy reaches ~0.3 m/s here)


def test_load_locomotion_errors(tmp_path):
    with pytest.raises(RpgkitError, match="file not found"):
        load_locomotion(str(tmp_path / "nope.onnx"))


def test_rpgkit_locomotion_onnx_round_trip(tmp_path, robot23):
    import torch

    from rpgkit.policy.onnx import PolicyMetadata, export_onnx

    terms = (
        ("root_ang_vel", 3),
        ("projected_gravity", 3),
        ("joint_pos", 23),
        ("joint_vel", 23),
        ("actions", 23),
        ("command", 3),
    )
    meta = PolicyMetadata.for_robot(robot23, kind="locomotion", obs_terms=terms)
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(78, 32), torch.nn.ELU(), torch.nn.Linear(32, 23))
    path = export_onnx(net, meta, tmp_path / "loco.onnx")
    pol = load_locomotion(str(path))
    assert isinstance(pol, OnnxLocomotionPolicy)
    pol.set_command((0.5, 0.0), 0.1)
    out = pol.act(_inp(robot23))
    x = np.concatenate([np.zeros(3), [0, 0, -1.0], np.zeros(69), [0.5, 0.0, 0.1]]).astype(np.float32)
    with torch.no_grad():
        expect = net(torch.from_numpy(x)[None])[0].numpy()
    assert np.allclose(out.action, expect, atol=1e-5)
    assert np.allclose(out.joint_target, robot23.default_joint_pos + 0.25 * expect, atol=1e-5)
    expert = PolicyMetadata.for_robot(robot23, kind="expert", obs_terms=terms)
    export_onnx(net, expert, tmp_path / "expert.onnx")
    with pytest.raises(RpgkitError, match="expected 'locomotion'"):
        OnnxLocomotionPolicy(tmp_path / "expert.onnx")


@pytest.mark.slow
def test_shipped_stand_policy_stands():
    """rpgkit's own stand policy (rpgkit/assets/stand.pt) in the locomotion slot stands in MuJoCo."""
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(repo / "benchmarks"))
    from ship_stand_policy import stand_time

    from rpgkit.deploy.session import load_locomotion_slot
    from rpgkit.policy.interface import ZeroActionPolicy
    from rpgkit.robot import load_robot

    stand = load_locomotion_slot("stand")
    assert stand.name.startswith("stand")
    t_stand = stand_time(stand, 10.0)
    t_zero = stand_time(ZeroActionPolicy(load_robot("g1_23dof", gains="pbhc", default_pose="pbhc")), 10.0)
    assert t_zero < 2.0  # the PD stance alone falls: standing is the policy's doing
    assert t_stand >= 10.0
