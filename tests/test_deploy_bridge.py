"""Robot bridge against a fake DDS layer: joint mapping, locked wrists, torque/velocity safety, watchdogs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rpgkit.deploy.bridge import (
    NUM_MOTORS,
    BridgeMode,
    DryRunDds,
    JointMap,
    RobotBridge,
    SafetyConfig,
    UnitreeSdk2Dds,
    projected_gravity_wxyz,
    standing_lowstate,
)
from rpgkit.errors import RpgkitError


class FakeDds:
    """Stands in for unitree_sdk2py: the test sets the robot state; published commands are kept."""

    def __init__(self, state=None) -> None:
        self.state = state
        self.sent = []

    def read_lowstate(self):
        return self.state

    def publish_lowcmd(self, cmd) -> None:
        self.sent.append(cmd)

    def close(self) -> None:
        pass


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def rig(robot23):
    clock = Clock()
    dds = FakeDds(standing_lowstate(robot23, 0.0))
    bridge = RobotBridge(robot23, dds, SafetyConfig(), clock=clock)
    return robot23, clock, dds, bridge


def test_joint_map_23_to_29(robot23):
    jm = JointMap.for_robot(robot23)
    assert jm.motor_of_joint[:19].tolist() == list(range(19))  # legs, waist, left arm
    assert jm.motor_of_joint[19:].tolist() == [22, 23, 24, 25]  # right arm skips the left wrist
    assert jm.locked_motors.tolist() == [19, 20, 21, 26, 27, 28]  # PBHC dof_idx_23_to_29 complement
    x = np.arange(23.0)
    assert np.array_equal(jm.from_motors(jm.to_motors(x, -1.0)), x)


def test_active_command_maps_joints_and_holds_wrists(rig):
    robot, clock, dds, bridge = rig
    assert bridge.step().mode is BridgeMode.WAITING  # damping until the first target
    assert dds.sent[-1].damping
    target = robot.default_joint_pos + 0.002 * np.arange(23)
    bridge.command(target, robot.kp, robot.kd)
    st = bridge.step()
    assert st.mode is BridgeMode.ACTIVE and st.torque_clipped == 0
    cmd = dds.sent[-1]
    assert not cmd.damping
    assert cmd.q[25] == pytest.approx(target[22])  # right elbow
    assert cmd.kp[3] == robot.kp[3]
    wrists = [19, 20, 21, 26, 27, 28]
    assert np.all(cmd.q[wrists] == 0.0) and np.all(cmd.kp[wrists] == 40.0) and np.all(cmd.kd[wrists] == 1.0)


def test_torque_limit_moves_the_target(rig):
    robot, clock, dds, bridge = rig
    target = robot.default_joint_pos.copy()
    target[3] += 2.0  # knee: 200 N m/rad * 2 rad = 400 N m > 139 N m
    bridge.command(target, robot.kp, robot.kd)
    st = bridge.step()
    assert st.torque_clipped == 1
    cmd, s = dds.sent[-1], dds.state
    tau = cmd.kp * (cmd.q - s.q) - cmd.kd * s.dq
    effort = np.array([88, 88, 88, 139, 50, 50] * 2 + [88, 50, 50] + [25] * 14)
    assert np.all(np.abs(tau) <= effort + 1e-9)
    assert tau[3] == pytest.approx(139.0)


def test_velocity_fault_latches_damping_until_resume(rig):
    robot, clock, dds, bridge = rig
    bridge.command(robot.default_joint_pos, robot.kp, robot.kd)
    assert bridge.step().mode is BridgeMode.ACTIVE
    dq = np.zeros(NUM_MOTORS)
    dq[4] = 40.0  # ankle pitch limit 37 rad/s
    dds.state = replace(dds.state, dq=dq)
    st = bridge.step()
    assert st.mode is BridgeMode.DAMPING and "motor 4 velocity" in st.reason
    assert dds.sent[-1].damping and np.all(dds.sent[-1].kp == 0) and np.all(dds.sent[-1].kd == 8.0)
    dds.state = replace(dds.state, dq=np.zeros(NUM_MOTORS))
    bridge.command(robot.default_joint_pos, robot.kp, robot.kd)
    assert bridge.step().mode is BridgeMode.DAMPING  # latched
    bridge.resume()
    bridge.command(robot.default_joint_pos, robot.kp, robot.kd)
    assert bridge.step().mode is BridgeMode.ACTIVE


def test_watchdogs_and_tilt(rig):
    robot, clock, dds, bridge = rig
    bridge.command(robot.default_joint_pos, robot.kp, robot.kd)
    clock.t = 0.05
    dds.state = replace(dds.state, stamp=0.05)
    assert bridge.step().mode is BridgeMode.ACTIVE
    clock.t = 0.2  # pipeline stopped sending; state still fresh
    dds.state = replace(dds.state, stamp=0.2)
    st = bridge.step()
    assert st.mode is BridgeMode.DAMPING and st.reason == "commands stopped"

    bridge.resume()
    bridge.command(robot.default_joint_pos, robot.kp, robot.kd)
    clock.t = 0.3  # state 0.1 s old
    assert bridge.step().reason == "robot state is stale"

    bridge.resume()
    dds.state = replace(dds.state, stamp=0.3, imu_quat=np.array([np.cos(0.5), np.sin(0.5), 0, 0]))  # 57 deg roll
    bridge.command(robot.default_joint_pos, robot.kp, robot.kd)
    assert "tilt" in bridge.step().reason


def test_estop_is_final_and_bad_commands_fault(rig):
    robot, clock, dds, bridge = rig
    bridge.command(np.full(23, np.nan), robot.kp, robot.kd)
    assert bridge.step().mode is BridgeMode.DAMPING
    bridge.resume()
    bridge.estop("key x")
    bridge.resume()
    bridge.command(robot.default_joint_pos, robot.kp, robot.kd)
    st = bridge.step()
    assert st.mode is BridgeMode.ESTOP and st.reason == "key x" and dds.sent[-1].damping


def test_state_in_policy_order(rig):
    robot, clock, dds, bridge = rig
    s = bridge.state()
    assert np.allclose(s.joint_pos, robot.default_joint_pos)
    assert np.allclose(s.projected_gravity, [0, 0, -1])
    # 90 deg pitch nose-down: gravity points along body +x
    q = np.array([np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])
    assert np.allclose(projected_gravity_wxyz(q), [1, 0, 0], atol=1e-12)


def test_dry_run_publishes_nothing_but_records(robot23):
    dds = DryRunDds(standing_q=standing_lowstate(robot23, 0).q)
    bridge = RobotBridge(robot23, dds)
    bridge.command(robot23.default_joint_pos, robot23.kp, robot23.kd)
    assert bridge.step().mode is BridgeMode.ACTIVE
    assert len(dds.sent) == 1 and not dds.sent[0].damping


def test_missing_sdk_names_the_extra():
    try:
        import unitree_sdk2py  # noqa: F401
    except ImportError:
        with pytest.raises(RpgkitError, match=r"rpgkit\[robot\]"):
            UnitreeSdk2Dds("lo")
    else:
        pytest.skip("unitree_sdk2py is installed")
