"""One simulated G1 with an explicit PD torque loop: the plant of the sim2sim evaluator and of ``rpgkit deploy sim``.

MuJoCo runs at ``sim_dt`` with torque actuators; every physics step the world itself computes
``tau = clip(kp (q* - q) - kd qdot, -effort, effort)``, so gains, clipping and rates are exactly what
the caller asks for. A new target can take effect ``control_delay`` seconds after it is given (the
delay of a real control stack).

A robot built with ``actuator="position"`` gives the *training* plant instead: MuJoCo's position
actuators with the caller's gains, their damping integrated implicitly (``implicitfast``), as the
training env steps them. It exists to tell a plant mismatch from other sim-to-sim differences.

The four steps every single-world loop needs:

- :meth:`PdWorld.reset`: a root pose and joint state (default: the default pose at the default root
  height), then the lowest foot contact sphere put on the floor;
- :meth:`PdWorld.measure`: a :class:`~rpgkit.robot.RobotMeasurement` (orientation and gyro of the
  ``imu_body``);
- :meth:`PdWorld.step_pd`: hold a PD target for some physics steps, returning the mean torque;
- :meth:`PdWorld.fallen`: pelvis too low or tilted too far.
"""

from __future__ import annotations

import collections
import copy

import mujoco
import numpy as np

from rpgkit.errors import RpgkitError, UnknownNameError
from rpgkit.robot import Robot, RobotMeasurement, load_robot
from rpgkit.robot.state import GRAVITY_DIRECTION, quat_rotate_inverse_wxyz


def _as_slice(index: np.ndarray):
    """A contiguous index array as a slice (a view, no copy, on the per-physics-step path)."""
    if index.size and np.all(np.diff(index) == 1):
        return slice(int(index[0]), int(index[-1]) + 1)
    return index


class PdWorld:
    """One MuJoCo world of the G1 driven by an explicit PD loop, or by MuJoCo's position actuators (module docstring).

    Args:
        robot: a G1 built with ``actuator="motor"`` (default: ``variant`` at ``sim_dt``), or with
            ``actuator="position"`` for the training plant (module docstring).
        sim_dt: physics step [s].
        friction: sliding friction of the floor and the feet (None: the model's).
        imu_body: body whose orientation and angular velocity :meth:`measure` reports as the root's.
        control_delay: seconds from :meth:`step_pd` receiving a target to the target acting.
        fall_tilt: fallen when the horizontal part of the projected gravity exceeds this.
        fall_height: fallen when the pelvis is lower than this [m].
    """

    def __init__(self, robot: Robot | None = None, *, variant: str = "g1_23dof", sim_dt: float = 0.002,
                 friction: float | None = None, imu_body: str = "pelvis", control_delay: float = 0.0,
                 fall_tilt: float = 0.8, fall_height: float = 0.35) -> None:
        self.robot = robot if robot is not None else load_robot(variant, actuator="motor", sim_dt=sim_dt)
        if self.robot.config.actuator not in ("motor", "position"):
            raise RpgkitError(f"a PD world needs actuator 'motor' (explicit PD) or 'position' (MuJoCo's PD), "
                              f"got {self.robot.config.actuator!r}")
        self.implicit = self.robot.config.actuator == "position"
        self.sim_dt, self.fall_tilt, self.fall_height = sim_dt, fall_tilt, fall_height
        self.model = copy.deepcopy(self.robot.mj_model)
        self.model.opt.timestep = sim_dt
        self.idx = self.robot.mj_indices(self.model)
        if friction is not None:
            floor = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
            for g in [floor, *self.idx.foot_geoms.reshape(-1).tolist()]:
                self.model.geom_friction[g, 0] = friction
        self.data = mujoco.MjData(self.model)
        self.imu_body = imu_body
        self._imu = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, imu_body)
        if self._imu < 0:
            raise UnknownNameError("IMU body name", imu_body, self.robot.body_names)
        self._delay_steps = round(control_delay / sim_dt)
        self._qpos, self._qvel, self._act = (_as_slice(a) for a in (self.idx.qpos, self.idx.qvel, self.idx.actuator))
        self._pending: collections.deque = collections.deque()
        self._target = np.zeros(len(self.idx.qpos))
        self.physics_steps = 0

    def reset(self, joint_pos: np.ndarray | None = None, root_pos: np.ndarray | None = None,
              root_quat: np.ndarray | None = None, *, joint_vel: np.ndarray | None = None,
              root_lin_vel_w: np.ndarray | None = None, root_ang_vel_w: np.ndarray | None = None) -> None:
        """Put the robot in this state (zeros / default pose / default root height where None), feet on the floor.

        The PD target starts at the joint positions and pending (delayed) targets are dropped.
        """
        m, d, idx = self.model, self.data, self.idx
        mujoco.mj_resetData(m, d)
        d.qpos[:3] = [0.0, 0.0, self.robot.default_root_height] if root_pos is None else root_pos
        d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0] if root_quat is None else root_quat
        d.qpos[idx.qpos] = self.robot.default_joint_pos if joint_pos is None else joint_pos
        if root_lin_vel_w is not None:
            d.qvel[:3] = root_lin_vel_w
        if root_ang_vel_w is not None:  # the free joint's angular velocity is in the body frame
            d.qvel[3:6] = quat_rotate_inverse_wxyz(np.asarray(d.qpos[3:7]), root_ang_vel_w)
        if joint_vel is not None:
            d.qvel[idx.qvel] = joint_vel
        # Put the lowest foot contact sphere on the floor (clips are not always grounded exactly).
        mujoco.mj_kinematics(m, d)
        geoms = idx.foot_geoms.reshape(-1)
        d.qpos[2] -= np.min(d.geom_xpos[geoms, 2] - m.geom_size[geoms, 0])
        mujoco.mj_forward(m, d)
        self._pending.clear()
        self._target = d.qpos[idx.qpos].copy()
        self.physics_steps = 0

    def measure(self) -> RobotMeasurement:
        """The robot's state now; orientation and gyro are the ``imu_body``'s (the pelvis by default)."""
        d, idx = self.data, self.idx
        quat = d.qpos[3:7].copy()
        ang_vel_b = d.qvel[3:6].copy()
        if self.imu_body != "pelvis":
            quat = d.xquat[self._imu].copy()
            vel = np.empty(6)
            mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, self._imu, vel, 1)
            ang_vel_b = vel[:3]
        return RobotMeasurement(
            joint_pos=d.qpos[idx.qpos].copy(),
            joint_vel=d.qvel[idx.qvel].copy(),
            root_pos=d.qpos[:3].copy(),
            root_quat=quat,
            root_lin_vel_b=quat_rotate_inverse_wxyz(quat, d.qvel[:3]),
            root_ang_vel_b=ang_vel_b,
            projected_gravity=quat_rotate_inverse_wxyz(quat, GRAVITY_DIRECTION),
            root_lin_vel_w=d.qvel[:3].copy(),
            stamp=float(d.time),
        )

    def step_pd(self, joint_target: np.ndarray, kp: np.ndarray, kd: np.ndarray, substeps: int) -> np.ndarray:
        """Give a new PD target (J,) [rad] and run ``substeps`` physics steps; returns the mean torque (J,) [N m].

        The gains act at once; the target after ``control_delay`` (until then the previous one holds).
        """
        m, d = self.model, self.data
        self._pending.append((self.physics_steps + self._delay_steps, np.asarray(joint_target, dtype=np.float64)))
        effort = self.robot.effort_limit
        tau_sum = np.zeros(len(self._target))
        if self.implicit:
            self._set_gains(np.asarray(kp, dtype=np.float64), np.asarray(kd, dtype=np.float64))
        for _ in range(substeps):
            while self._pending and self._pending[0][0] <= self.physics_steps:
                self._target = self._pending.popleft()[1]
            if self.implicit:  # MuJoCo evaluates the PD (forcerange clips it); report the force it applied
                d.ctrl[self._act] = self._target
                mujoco.mj_step(m, d)
                tau = d.actuator_force[self._act]
            else:
                tau = np.clip(kp * (self._target - d.qpos[self._qpos]) - kd * d.qvel[self._qvel], -effort, effort)
                d.ctrl[self._act] = tau
                mujoco.mj_step(m, d)
            tau_sum += tau
            self.physics_steps += 1
        return tau_sum / max(substeps, 1)

    def _set_gains(self, kp: np.ndarray, kd: np.ndarray) -> None:
        """Write the position actuators' gains (per call: as cheap as checking whether they changed)."""
        act = self.idx.actuator
        self.model.actuator_gainprm[act, 0] = kp
        self.model.actuator_biasprm[act, 1] = -kp
        self.model.actuator_biasprm[act, 2] = -kd

    def fallen(self) -> bool:
        """Pelvis below ``fall_height`` or tilted past ``fall_tilt`` (horizontal projected gravity)."""
        d = self.data
        g = quat_rotate_inverse_wxyz(d.qpos[3:7], GRAVITY_DIRECTION)
        return bool(np.linalg.norm(g[:2]) > self.fall_tilt or d.qpos[2] < self.fall_height)
