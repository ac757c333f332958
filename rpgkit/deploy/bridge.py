"""Robot bridge: joint targets from the pipeline -> Unitree G1 low-level commands, with safety.

Layers, each replaceable:

- :class:`DdsLayer` moves raw 29-motor messages: :class:`UnitreeSdk2Dds` talks to a real G1 through
  ``unitree_sdk2py`` (optional extra ``pip install 'rpgkit[robot]'``, imported only when used);
  :class:`DryRunDds` publishes nothing (it records what would be sent) and reads state from an inner
  layer or reports a robot standing still; tests use a fake layer of their own.
- :class:`JointMap` maps the policy's joint order (23-DOF: wrists locked) to the G1's 29 motors. The
  six wrist motors of a 23-DOF policy are held at 0 rad with PBHC's ``locked_kp`` 40 / ``locked_kd`` 1.
- :class:`RobotBridge` keeps the latest target from the 50 Hz pipeline and, on every ``step()`` of
  the low-level loop (e.g. 500 Hz), checks the robot and publishes one command. Safety:

  * torque: the target is moved so the PD torque ``kp (q* - q) - kd dq`` stays within the effort
    limits (times ``torque_scale``), and targets stay within the joint limits;
  * velocity: a joint faster than its velocity limit (times ``velocity_scale``) is a fault;
  * tilt: the pelvis tilting past ``max_tilt`` (projected-gravity horizontal norm) is a fault;
  * watchdogs: no new command for ``command_timeout`` s, or no fresh robot state for
    ``state_timeout`` s, is a fault;
  * any fault latches **damping mode** (kp 0, kd ``damping_kd``, no feed-forward torque: the joints
    brake and the robot sags safely) until :meth:`RobotBridge.resume`; :meth:`RobotBridge.estop` (the
    e-stop key / button) latches damping that only a new bridge clears.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.robot import Robot, RobotMeasurement, load_robot, projected_gravity_wxyz

NUM_MOTORS = 29  # G1 motor indices 0..28 follow rpgkit's g1_29dof joint order
HG_MOTOR_SLOTS = 35  # unitree_hg LowCmd_/LowState_ carry 35 motor entries; the G1 uses the first 29


@dataclass(frozen=True)
class MotorCommand:
    """One low-level command for the 29 motors (arrays (29,), G1 motor order; rad, rad/s, N m)."""

    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    damping: bool = False  # True when this is a damping-mode command


@dataclass(frozen=True)
class LowState:
    """The robot's low-level state (arrays (29,), G1 motor order).

    Attributes:
        stamp: when it was received, on the bridge's clock [s].
        q, dq, tau_est: motor angle [rad], velocity [rad/s], estimated torque [N m].
        imu_quat: pelvis IMU orientation, wxyz (unitree_hg order).
        gyro: pelvis angular velocity in the IMU frame [rad/s].
        mode_machine: G1 firmware mode, echoed back in every command.
    """

    stamp: float
    q: np.ndarray
    dq: np.ndarray
    tau_est: np.ndarray
    imu_quat: np.ndarray
    gyro: np.ndarray
    mode_machine: int = 0


class DdsLayer(Protocol):
    def read_lowstate(self) -> LowState | None:
        """The newest state received, or None before the first one."""
        ...

    def publish_lowcmd(self, cmd: MotorCommand) -> None: ...

    def close(self) -> None: ...


class UnitreeSdk2Dds:
    """The real G1 through ``unitree_sdk2py`` (``rt/lowcmd`` / ``rt/lowstate``, unitree_hg messages).

    Args:
        interface: network interface wired to the robot (e.g. ``eth0``); ``lo`` for a local simulator.
        domain_id: DDS domain (0 = robot, 1 = Unitree's simulator convention).
        clock: time source for state stamps [s].
    """

    def __init__(self, interface: str, domain_id: int = 0, clock: Callable[[], float] = time.monotonic) -> None:
        try:
            from unitree_sdk2py.core.channel import ChannelFactoryInitialize, ChannelPublisher, ChannelSubscriber
            from unitree_sdk2py.idl.default import unitree_hg_msg_dds__LowCmd_
            from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_
            from unitree_sdk2py.utils.crc import CRC
        except ImportError:
            raise RpgkitError(
                "the robot bridge needs unitree_sdk2py, which is not installed; install the optional extra "
                "with `pip install 'rpgkit[robot]'` (or use --dry-run)"
            ) from None
        self._clock = clock
        ChannelFactoryInitialize(domain_id, interface)
        self._msg = unitree_hg_msg_dds__LowCmd_()
        self._crc = CRC()
        self._pub = ChannelPublisher("rt/lowcmd", LowCmd_)
        self._pub.Init()
        self._latest: LowState | None = None
        self._sub = ChannelSubscriber("rt/lowstate", LowState_)
        self._sub.Init(self._on_state, 10)

    def _on_state(self, msg) -> None:
        ms = msg.motor_state
        self._latest = LowState(
            stamp=self._clock(),
            q=np.array([ms[i].q for i in range(NUM_MOTORS)]),
            dq=np.array([ms[i].dq for i in range(NUM_MOTORS)]),
            tau_est=np.array([ms[i].tau_est for i in range(NUM_MOTORS)]),
            imu_quat=np.array(msg.imu_state.quaternion, dtype=np.float64),
            gyro=np.array(msg.imu_state.gyroscope, dtype=np.float64),
            mode_machine=int(msg.mode_machine),
        )

    def read_lowstate(self) -> LowState | None:
        return self._latest

    def publish_lowcmd(self, cmd: MotorCommand) -> None:
        m = self._msg
        m.mode_pr = 0  # ankles in pitch/roll mode, as the policies are trained
        if self._latest is not None:
            m.mode_machine = self._latest.mode_machine
        for i in range(NUM_MOTORS):
            mc = m.motor_cmd[i]
            mc.mode = 1  # enabled
            mc.q, mc.dq, mc.tau = float(cmd.q[i]), float(cmd.dq[i]), float(cmd.tau[i])
            mc.kp, mc.kd = float(cmd.kp[i]), float(cmd.kd[i])
        m.crc = self._crc.Crc(m)
        self._pub.Write(m)

    def close(self) -> None:
        self._sub.Close()
        self._pub.Close()


class DryRunDds:
    """Publishes nothing: keeps every command it would have sent in ``sent``.

    State comes from ``inner`` (e.g. a real robot, read-only) or, without one, from a robot standing
    still in ``standing_q`` (29,) with a level IMU, stamped with ``clock``.
    """

    def __init__(
        self,
        inner: DdsLayer | None = None,
        standing_q: np.ndarray | None = None,
        clock: Callable[[], float] = time.monotonic,
        keep: int = 10_000,
    ) -> None:
        self.inner = inner
        self.clock = clock
        self.standing_q = np.zeros(NUM_MOTORS) if standing_q is None else np.asarray(standing_q, dtype=np.float64)
        self.sent: list[MotorCommand] = []
        self._keep = keep

    def read_lowstate(self) -> LowState | None:
        if self.inner is not None:
            return self.inner.read_lowstate()
        z = np.zeros(NUM_MOTORS)
        return LowState(self.clock(), self.standing_q.copy(), z, z.copy(), np.array([1.0, 0, 0, 0]), np.zeros(3))

    def publish_lowcmd(self, cmd: MotorCommand) -> None:
        self.sent.append(cmd)
        del self.sent[: -self._keep]

    def close(self) -> None:
        if self.inner is not None:
            self.inner.close()


@dataclass(frozen=True)
class JointMap:
    """Policy joint order <-> the 29 G1 motors.

    Attributes:
        motor_of_joint: (J,) motor index of each policy joint.
        locked_motors: motors the policy does not drive (the wrists of a 23-DOF policy).
        locked_q, locked_kp, locked_kd: how locked motors are held [rad], [N m/rad], [N m s/rad].
    """

    joint_names: tuple[str, ...]
    motor_of_joint: np.ndarray
    locked_motors: np.ndarray
    locked_q: float = 0.0
    locked_kp: float = 40.0  # PBHC deploy/single.yaml
    locked_kd: float = 1.0

    @classmethod
    def for_robot(cls, robot: Robot, locked_kp: float = 40.0, locked_kd: float = 1.0) -> JointMap:
        motors = load_robot("g1_29dof").joint_names
        missing = [n for n in robot.joint_names if n not in motors]
        if missing:
            raise RpgkitError(f"joints {missing} are not G1 motors; valid motors: {list(motors)}")
        idx = np.array([motors.index(n) for n in robot.joint_names])
        locked = np.array(sorted(set(range(NUM_MOTORS)) - set(idx.tolist())), dtype=int)
        return cls(tuple(robot.joint_names), idx, locked, 0.0, locked_kp, locked_kd)

    def to_motors(self, x: np.ndarray, fill: float) -> np.ndarray:
        out = np.full(NUM_MOTORS, fill, dtype=np.float64)
        out[self.motor_of_joint] = x
        return out

    def from_motors(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=np.float64)[self.motor_of_joint]


@dataclass(frozen=True)
class SafetyConfig:
    """Safety limits of the bridge.

    Attributes:
        torque_scale: PD torque is kept within ``torque_scale * effort_limit``.
        velocity_scale: a joint faster than ``velocity_scale * velocity_limit`` is a fault.
        max_tilt: fault when the horizontal norm of the projected gravity exceeds this (0.7 ~ 44 deg).
        command_timeout: fault when the pipeline sent no target for this long [s].
        state_timeout: fault when no robot state newer than this arrived [s].
        damping_kd: joint damping in damping mode [N m s/rad].
    """

    torque_scale: float = 1.0
    velocity_scale: float = 1.0
    max_tilt: float = 0.7
    command_timeout: float = 0.1
    state_timeout: float = 0.05
    damping_kd: float = 8.0


class BridgeMode(enum.Enum):
    WAITING = "waiting"  # no target yet: damping, not a fault
    ACTIVE = "active"
    DAMPING = "damping"  # latched by a fault until resume()
    ESTOP = "estop"  # latched for good


@dataclass(frozen=True)
class BridgeStatus:
    mode: BridgeMode
    reason: str = ""
    torque_clipped: int = 0  # joints whose target was moved to respect the torque limit this step


@dataclass
class RobotBridge:
    """Targets in, safe motor commands out. Call :meth:`command` at the policy rate and :meth:`step`
    at the low-level rate (each ``step`` publishes exactly one command)."""

    robot: Robot
    dds: DdsLayer
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    clock: Callable[[], float] = time.monotonic
    joint_map: JointMap | None = None
    _target: tuple | None = field(default=None, init=False)
    _mode: BridgeMode = field(default=BridgeMode.WAITING, init=False)
    _reason: str = field(default="no target yet", init=False)

    def __post_init__(self) -> None:
        if self.joint_map is None:
            self.joint_map = JointMap.for_robot(self.robot)
        m = load_robot("g1_29dof")  # motor limits
        self._effort = m.effort_limit * self.safety.torque_scale
        self._vel_limit = m.velocity_limit * self.safety.velocity_scale
        self._lower, self._upper = m.joint_lower, m.joint_upper

    @property
    def mode(self) -> BridgeMode:
        return self._mode

    @property
    def reason(self) -> str:
        """Why the bridge is not active (the latched fault or e-stop; empty while active)."""
        return self._reason

    def state(self) -> RobotMeasurement | None:
        """The newest robot state in the policy's joint order; root position and linear velocity are
        unknown on the robot (zeros)."""
        s = self.dds.read_lowstate()
        if s is None:
            return None
        jm = self.joint_map
        z = np.zeros(3)
        return RobotMeasurement(
            joint_pos=jm.from_motors(s.q),
            joint_vel=jm.from_motors(s.dq),
            root_pos=z,
            root_quat=s.imu_quat.copy(),
            root_lin_vel_b=z.copy(),
            root_ang_vel_b=s.gyro.copy(),
            projected_gravity=projected_gravity_wxyz(s.imu_quat),
            stamp=s.stamp,
        )

    def command(self, joint_target: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        """The newest PD target (J,) [rad] with its gains (J,), in the policy's joint order."""
        n = len(self.joint_map.joint_names)
        arrays = [np.asarray(a, dtype=np.float64).reshape(-1) for a in (joint_target, kp, kd)]
        if any(a.shape != (n,) for a in arrays) or not all(np.isfinite(a).all() for a in arrays):
            self._fault(f"bad command: expected finite arrays of {n} joints")
            return
        self._target = (self.clock(), *arrays)
        if self._mode is BridgeMode.WAITING:
            self._mode, self._reason = BridgeMode.ACTIVE, ""

    def estop(self, reason: str = "e-stop") -> None:
        self._mode, self._reason = BridgeMode.ESTOP, reason

    def resume(self) -> None:
        """Leave a latched damping mode (not an e-stop); the next command makes the bridge active."""
        if self._mode is BridgeMode.DAMPING:
            self._mode, self._reason, self._target = BridgeMode.WAITING, "resumed; no target yet", None

    def _fault(self, reason: str) -> None:
        if self._mode is not BridgeMode.ESTOP:
            self._mode, self._reason = BridgeMode.DAMPING, reason

    def _check(self, now: float, s: LowState | None) -> None:
        cfg = self.safety
        if self._mode is not BridgeMode.ACTIVE:
            return
        if s is None or now - s.stamp > cfg.state_timeout:
            self._fault("robot state is stale" if s is not None else "no robot state")
        elif np.any(np.abs(s.dq) > self._vel_limit):
            j = int(np.argmax(np.abs(s.dq) / self._vel_limit))
            self._fault(f"motor {j} velocity {s.dq[j]:.1f} rad/s exceeds {self._vel_limit[j]:.1f}")
        elif np.linalg.norm(projected_gravity_wxyz(s.imu_quat)[:2]) > cfg.max_tilt:
            self._fault("pelvis tilt beyond max_tilt (fall?)")
        elif self._target is None or now - self._target[0] > cfg.command_timeout:
            self._fault("commands stopped")

    def damping_command(self) -> MotorCommand:
        z = np.zeros(NUM_MOTORS)
        return MotorCommand(z, z.copy(), z.copy(), z.copy(), np.full(NUM_MOTORS, self.safety.damping_kd), True)

    def step(self, now: float | None = None) -> BridgeStatus:
        """Check safety and publish one command (damping unless active)."""
        now = self.clock() if now is None else now
        s = self.dds.read_lowstate()
        self._check(now, s)
        if self._mode is not BridgeMode.ACTIVE:
            self.dds.publish_lowcmd(self.damping_command())
            return BridgeStatus(self._mode, self._reason)
        jm = self.joint_map
        _, q_star, kp, kd = self._target
        q_t = jm.to_motors(q_star, jm.locked_q)
        kp_t = jm.to_motors(kp, jm.locked_kp)
        kd_t = jm.to_motors(kd, jm.locked_kd)
        q_t = np.clip(q_t, self._lower, self._upper)
        # Move the target so that the servo's PD torque stays inside the effort limit.
        tau = kp_t * (q_t - s.q) - kd_t * s.dq
        tau_ok = np.clip(tau, -self._effort, self._effort)
        clipped = np.abs(tau - tau_ok) > 1e-9
        safe = kp_t > 0
        q_t = np.where(clipped & safe, s.q + (tau_ok + kd_t * s.dq) / np.where(safe, kp_t, 1.0), q_t)
        z = np.zeros(NUM_MOTORS)
        self.dds.publish_lowcmd(MotorCommand(q_t, z, z.copy(), kp_t, kd_t))
        return BridgeStatus(BridgeMode.ACTIVE, "", int(clipped.sum()))


def standing_lowstate(robot: Robot, stamp: float) -> LowState:
    """A level robot standing still in its default pose (for dry runs and tests)."""
    jm = JointMap.for_robot(robot)
    z = np.zeros(NUM_MOTORS)
    return LowState(
        stamp, jm.to_motors(robot.default_joint_pos, 0.0), z, z.copy(), np.array([1.0, 0, 0, 0]), np.zeros(3)
    )


__all__ = [
    "BridgeMode",
    "BridgeStatus",
    "DdsLayer",
    "DryRunDds",
    "JointMap",
    "LowState",
    "MotorCommand",
    "RobotBridge",
    "SafetyConfig",
    "UnitreeSdk2Dds",
    "projected_gravity_wxyz",
    "standing_lowstate",
]
