"""Batched MuJoCo simulation of N G1 worlds.

``BatchSim`` is the backend-neutral interface the training env talks to (arrays batched first, policy
joint order, wxyz quaternions, world frame unless said otherwise: numpy here, ``jax.Array`` from the MJX
backend; ``rpgkit.sim.as_tensor`` takes either to torch, inputs may be torch tensors). ``MujocoCpuSim`` implements
it on the CPU: the whole batch's full-physics state lives in one ``(N, nstate)`` array and one control
step (``decimation`` physics steps) of all worlds is a single ``mujoco.rollout`` call, which steps the
worlds on a persistent thread pool with the GIL released. ``rpgkit.sim.mjx_backend.MjxSim`` implements
the same interface on MJX (GPU); ``rpgkit.sim.make_sim`` picks one by name.

PD control runs at the physics rate inside ``mj_step`` (position actuators of ``rpgkit.robot``:
``tau = kp (q* - q) - kd qd`` clipped to the effort limit).
"""

from __future__ import annotations

import copy
import os
from abc import ABC, abstractmethod

import mujoco
import mujoco.rollout
import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.robot import Robot, default_qpos
from rpgkit.sim.model import build_sim_model
from rpgkit.sim.randomization import DomainRandConfig, ModelRandomizer, WorldParams
from rpgkit.sim.tensors import as_numpy


class BatchSim(ABC):
    """N simulated G1 worlds stepped together at the control rate.

    Shapes: N worlds, J joints (policy order), B = 27 tracked points. Units: m, rad, s, N, N m.
    """

    robot: Robot
    num_worlds: int
    num_joints: int
    sim_dt: float  # physics step [s]
    decimation: int  # physics steps per control step
    params: WorldParams  # per-world randomized parameters

    @property
    def control_dt(self) -> float:
        return self.sim_dt * self.decimation

    @abstractmethod
    def step(self, joint_targets: np.ndarray) -> None:
        """Advance every world by one control step holding PD targets ``joint_targets`` (N, J) [rad]."""

    @abstractmethod
    def set_state(
        self,
        ids: np.ndarray,
        root_pos: np.ndarray,
        root_quat: np.ndarray,
        root_lin_vel: np.ndarray,
        root_ang_vel: np.ndarray,
        joint_pos: np.ndarray,
        joint_vel: np.ndarray,
    ) -> None:
        """Overwrite the state of worlds ``ids`` (n,): root pose/velocity (world frame linear, **body**
        frame angular, as MuJoCo's free joint), joints (n, J); sensors are recomputed."""

    @abstractmethod
    def randomize(self, ids: np.ndarray) -> None:
        """Draw new model parameters for worlds ``ids`` (no-op when randomization is off)."""

    @abstractmethod
    def push(self, ids: np.ndarray, lin_vel: np.ndarray) -> None:
        """Add ``lin_vel`` (n, 3) [m/s] to the root velocity of worlds ``ids``."""

    def get_state(self, ids: np.ndarray) -> dict[str, np.ndarray]:
        """Copies of the state of worlds ``ids``: the keyword arguments of :meth:`set_state`."""
        ids = np.asarray(ids, dtype=int)
        return {
            k: np.array(getattr(self, k)[ids])
            for k in ("root_pos", "root_quat", "root_lin_vel", "root_ang_vel", "joint_pos", "joint_vel")
        }

    def close(self) -> None:  # noqa: B027 - optional hook, nothing to release by default
        """Release threads or device memory (the env calls it when done)."""

    def reset(self, ids: np.ndarray, root_height: float | None = None) -> None:
        """Put worlds ``ids`` back into the robot's default standing pose at rest."""
        ids = np.asarray(ids, dtype=int)
        n = len(ids)
        robot = self.robot
        pos = np.tile([0.0, 0.0, robot.default_root_height if root_height is None else root_height], (n, 1))
        self.set_state(
            ids,
            pos,
            np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
            np.zeros((n, 3)),
            np.zeros((n, 3)),
            np.tile(robot.default_joint_pos, (n, 1)),
            np.zeros((n, self.num_joints)),
        )

    # --- state (views valid until the next step/set_state) ---
    root_pos: np.ndarray  # (N, 3)
    root_quat: np.ndarray  # (N, 4) wxyz
    root_lin_vel: np.ndarray  # (N, 3) world frame
    root_ang_vel: np.ndarray  # (N, 3) body frame (gyro)
    joint_pos: np.ndarray  # (N, J)
    joint_vel: np.ndarray  # (N, J)
    body_pos: np.ndarray  # (N, B, 3)
    body_quat: np.ndarray  # (N, B, 4)
    body_lin_vel: np.ndarray  # (N, B, 3)
    body_ang_vel: np.ndarray  # (N, B, 3)
    joint_torque: np.ndarray  # (N, J) actuator torque at the last physics step
    foot_contact: np.ndarray  # (N, 2) bool
    foot_force: np.ndarray  # (N, 2, 3) ground reaction force on each foot (world frame)
    collision: np.ndarray  # (N,) bool, any self-collision capsule touches something


class MujocoCpuSim(BatchSim):
    """``BatchSim`` on the CPU with ``mujoco.rollout`` over per-world models (see module docstring).

    Args:
        robot: the G1 (its gains, actuator mode and ``sim_dt`` are used; ``actuator="position"``).
        num_worlds: N.
        decimation: physics steps per control step (4: 200 Hz physics, 50 Hz control).
        num_threads: rollout threads (default: ``os.cpu_count()``); 1 steps on the calling thread.
        randomization: per-world domain randomization (None: nominal model everywhere).
        seed: seed of the randomization generator.
    """

    def __init__(
        self,
        robot: Robot,
        num_worlds: int,
        *,
        decimation: int = 4,
        num_threads: int | None = None,
        randomization: DomainRandConfig | None = None,
        seed: int = 0,
    ) -> None:
        if robot.config.actuator != "position":
            raise RpgkitError(f"MujocoCpuSim needs actuator='position' (PD in mj_step), got {robot.config.actuator!r}")
        if num_worlds < 1 or decimation < 1:
            raise RpgkitError(f"num_worlds and decimation must be >= 1, got {num_worlds}, {decimation}")
        self.robot = robot
        self.num_worlds, self.num_joints, self.decimation = num_worlds, robot.num_joints, decimation
        self.nominal, self.layout = build_sim_model(robot)
        self.sim_dt = float(self.nominal.opt.timestep)
        self.rand_cfg = randomization if randomization is not None else DomainRandConfig(enabled=False)
        self.rng = np.random.default_rng(seed)
        self.params = WorldParams.nominal(num_worlds, self.num_joints)
        if self.rand_cfg.enabled:
            self.models = [copy.deepcopy(self.nominal) for _ in range(num_worlds)]
            self._randomizer = ModelRandomizer(
                self.nominal,
                robot.kp,
                robot.kd,
                self.layout.actuator,
                self.layout.foot_geoms,
                self.layout.floor_geom,
            )
        else:
            self.models = [self.nominal] * num_worlds
        self.num_threads = max(1, num_threads or os.cpu_count() or 1)
        self._pool = mujoco.rollout.Rollout(nthread=self.num_threads) if self.num_threads > 1 else None
        self._datas = [mujoco.MjData(self.nominal) for _ in range(self.num_threads)]
        L = self.layout
        self._state_out = np.zeros((num_worlds, decimation, L.nstate))
        self._sens_out = np.zeros((num_worlds, decimation, L.nsensordata))
        self._ctrl = np.zeros((num_worlds, decimation, self.nominal.nu))
        self.state = np.zeros((num_worlds, L.nstate))
        self.sensordata = np.zeros((num_worlds, L.nsensordata))
        self._last_targets = np.tile(robot.default_joint_pos, (num_worlds, 1))
        self._sub = np.arange(decimation)
        all_ids = np.arange(num_worlds)
        self.randomize(all_ids)
        q = np.tile(default_qpos(robot), (num_worlds, 1))
        self._set_qpos_qvel(all_ids, q, np.zeros((num_worlds, self.nominal.nv)))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    # --- stepping ---
    def step(self, joint_targets: np.ndarray) -> None:
        targets = as_numpy(joint_targets)
        if targets.shape != (self.num_worlds, self.num_joints):
            raise RpgkitError(
                f"step: joint_targets must be ({self.num_worlds}, {self.num_joints}), got {targets.shape}"
            )
        # Control delay: physics steps s < delay still apply the previous control step's targets.
        late = self._sub[None, :] < self.params.ctrl_delay[:, None]  # (N, D)
        self._ctrl[:, :, self.layout.actuator] = np.where(
            late[..., None], self._last_targets[:, None], targets[:, None]
        )
        self._last_targets = targets.copy()
        kwargs = dict(nstep=self.decimation, state=self._state_out, sensordata=self._sens_out, skip_checks=True)
        if self._pool is not None:
            self._pool.rollout(self.models, self._datas, self.state, self._ctrl, **kwargs)
        else:
            mujoco.rollout.rollout(self.models, self._datas[0], self.state, self._ctrl, **kwargs)
        self.state[:] = self._state_out[:, -1]
        self.sensordata[:] = self._sens_out[:, -1]

    # --- resets / perturbations ---
    def set_state(self, ids, root_pos, root_quat, root_lin_vel, root_ang_vel, joint_pos, joint_vel) -> None:
        ids = np.asarray(ids, dtype=int)
        if len(ids) == 0:
            return
        m = self.nominal
        qpos = np.zeros((len(ids), m.nq))
        qvel = np.zeros((len(ids), m.nv))
        qpos[:, 0:3], qpos[:, 3:7] = root_pos, root_quat / np.linalg.norm(root_quat, axis=-1, keepdims=True)
        qvel[:, 0:3], qvel[:, 3:6] = root_lin_vel, root_ang_vel
        L = self.layout
        qpos[:, L.joint_qpos - L.qpos.start] = joint_pos
        qvel[:, L.joint_qvel - L.qvel.start] = joint_vel
        self._last_targets[ids] = joint_pos
        self._set_qpos_qvel(ids, qpos, qvel)

    def _set_qpos_qvel(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        L = self.layout
        self.state[ids] = 0.0
        self.state[ids, L.qpos] = qpos
        self.state[ids, L.qvel] = qvel
        d = self._datas[0]
        for k, i in enumerate(ids):  # resets are rare: one mj_forward per reset world for its sensors
            mujoco.mj_setState(self.models[i], d, self.state[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)
            d.ctrl[L.actuator] = qpos[k, L.joint_qpos - L.qpos.start]
            mujoco.mj_forward(self.models[i], d)
            self.sensordata[i] = d.sensordata

    def randomize(self, ids: np.ndarray) -> None:
        if not self.rand_cfg.enabled:
            return
        ids = np.asarray(ids, dtype=int)
        self.params.sample_into(ids, self.rand_cfg, self.rng)
        for i in ids:
            self._randomizer.apply(self.models[i], self.params, int(i))

    def push(self, ids: np.ndarray, lin_vel: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=int)
        self.state[ids, self.layout.qvel.start : self.layout.qvel.start + 3] += as_numpy(lin_vel)

    # --- state views ---
    @property
    def root_pos(self) -> np.ndarray:
        return self.state[:, self.layout.qpos.start : self.layout.qpos.start + 3]

    @property
    def root_quat(self) -> np.ndarray:
        return self.state[:, self.layout.qpos.start + 3 : self.layout.qpos.start + 7]

    @property
    def root_lin_vel(self) -> np.ndarray:
        return self.state[:, self.layout.qvel.start : self.layout.qvel.start + 3]

    @property
    def root_ang_vel(self) -> np.ndarray:
        return self.state[:, self.layout.qvel.start + 3 : self.layout.qvel.start + 6]

    @property
    def joint_pos(self) -> np.ndarray:
        return self.state[:, self.layout.joint_qpos]

    @property
    def joint_vel(self) -> np.ndarray:
        return self.state[:, self.layout.joint_qvel]

    @property
    def body_pos(self) -> np.ndarray:
        return self.sensordata[:, self.layout.body_pos]

    @property
    def body_quat(self) -> np.ndarray:
        return self.sensordata[:, self.layout.body_quat]

    @property
    def body_lin_vel(self) -> np.ndarray:
        return self.sensordata[:, self.layout.body_lin_vel]

    @property
    def body_ang_vel(self) -> np.ndarray:
        return self.sensordata[:, self.layout.body_ang_vel]

    @property
    def joint_torque(self) -> np.ndarray:
        return self.sensordata[:, self.layout.joint_torque]

    @property
    def foot_contact(self) -> np.ndarray:
        return self.sensordata[:, self.layout.foot_found] > 0

    @property
    def foot_force(self) -> np.ndarray:
        return -self.sensordata[:, self.layout.foot_force]  # the sensor reports the foot's force on the floor

    @property
    def collision(self) -> np.ndarray:
        if len(self.layout.collision) == 0:
            return np.zeros(self.num_worlds, dtype=bool)
        return (self.sensordata[:, self.layout.collision] > 0).any(axis=1)
