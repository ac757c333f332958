"""``BatchSim`` on MJX (MuJoCo XLA): all N worlds in one jit-compiled, vmapped JAX program.

It runs where JAX runs: a GPU with a CUDA build of ``jax``, else JAX's CPU device (slow, but the same
program, which is how CI checks it against ``MujocoCpuSim``). The model is the CPU backend's
(``build_sim_model``: sphere feet, self-collision capsules, position actuators, so the PD law runs inside
every physics step); per-world domain randomization (masses, torso CoM, friction, PD gains, control
delay, pushes) is applied inside the program from parameter arrays of shape (N, ...), drawn by the
same ``WorldParams`` generator as on the CPU (same seed, same draws).

Where MJX differs from MuJoCo on the CPU, and what this backend does about it:

* Contact sensors: MJX implements neither body matching nor the net-force reduction, so the model is
  built without them (``contact_sensors=False``) and foot contact, ground reaction force and capsule
  collisions come from MJX's contact list and constraint forces instead.
* Solver caps: under ``vmap`` the constraint solver's loop runs until the slowest world converges and
  the line search always runs its full count, so the caps are lowered from MuJoCo's 100 and 50 to
  ``iterations=6`` and ``ls_iterations=8``: the most the CPU solver uses on the training motions (2.4
  Newton iterations and 3 line-search evaluations on average). Lower caps are faster but visibly change
  fast motions: with 4 iterations MuJoCo itself drifts 5e-4 rad from its converged result in one step
  of a kick.
* Saturated actuators: MuJoCo's implicit integrator leaves an actuator held at its force limit out of
  the velocity derivative (``mjd_actuator_vel``); MJX's ``implicit`` keeps its ``-kd`` term, which moves
  a kick 1e-3 rad off in 20 ms when a waist motor saturates. The step here zeroes the velocity gain of
  such actuators for the integration (``_integration_model``), which makes float64 MJX agree with
  MuJoCo to 1e-14.
* Precision: float32 (JAX's default) instead of float64.
* Collisions: a capsule-capsule pair yields one contact (MuJoCo on the CPU: up to two when parallel).
* ``set_state`` recomputes the kinematic outputs (root, joints, tracked points) and the joint torque;
  foot contact, foot force and collision read zero for those worlds until the next ``step`` (a full
  forward pass would cost a physics step per reset; the env reads them only after stepping).

State comes back as ``jax.Array``s (views valid until the next call); ``rpgkit.sim.as_tensor`` shares
them with torch through DLPack, without a copy when torch is on the same device. ``step`` accepts torch
tensors the same way.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
from dataclasses import dataclass

import mujoco
import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.robot import Robot, default_qpos
from rpgkit.sim.batch import BatchSim
from rpgkit.sim.model import build_sim_model
from rpgkit.sim.randomization import COM_RANDOMIZED_LINK, MASS_RANDOMIZED_LINKS, DomainRandConfig, WorldParams

MJX_HINT = "the mjx backend needs the optional dependencies: pip install 'rpgkit[mjx]' (jax, mujoco-mjx)"


def import_mjx():
    """``(jax, mjx)``, or an RpgkitError saying how to install them."""
    # JAX grabs 75 % of every visible GPU's memory at start; torch shares the GPU here.
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    try:
        import jax

        with contextlib.redirect_stdout(io.StringIO()):  # mjx prints a line when warp is absent
            from mujoco import mjx
    except ImportError as e:
        raise RpgkitError(f"{MJX_HINT} ({e})") from e
    return jax, mjx


def jax_device(device: str | None):
    """The JAX device for a torch-style device string: ``cpu``, ``cuda`` or ``cuda:K`` (None: JAX's default)."""
    jax, _ = import_mjx()
    if device is None:
        return jax.devices()[0]
    kind, _, index = str(device).partition(":")
    if kind == "cpu":
        return jax.devices("cpu")[0]
    if kind == "cuda":
        try:
            gpus = jax.devices("gpu")
        except RuntimeError as e:
            raise RpgkitError(f"device {device!r}: JAX sees no GPU; install a CUDA build, e.g. pip install "
                              f"'jax[cuda12]==<the pinned jax version>' ({e})") from e
        k = int(index or 0)
        if k >= len(gpus):
            raise RpgkitError(f"device {device!r}: JAX sees {len(gpus)} GPU(s)")
        return gpus[k]
    raise RpgkitError(f"device {device!r}: expected cpu, cuda or cuda:K")


@dataclass(frozen=True)
class _Program:
    """Everything static about the compiled step (hashable: with the MJX model, the jit cache key)."""

    decimation: int
    actuator: tuple[int, ...]
    joint_qpos: tuple[int, ...]  # qpos indices of the joints (policy order)
    joint_qvel: tuple[int, ...]
    body_pos: tuple[int, ...]  # sensordata indices, flattened (27 * 3)
    body_quat: tuple[int, ...]
    body_lin_vel: tuple[int, ...]
    body_ang_vel: tuple[int, ...]
    joint_torque: tuple[int, ...]
    mass_bodies: tuple[int, ...]
    com_body: int
    friction_geoms: tuple[int, ...]
    foot_geoms: tuple[tuple[int, ...], ...]  # (2, 4)
    floor_geom: int
    collision_geoms: tuple[int, ...]
    num_points: int


def _world_model(P: _Program, m, p: dict):
    """The nominal MJX model with one world's randomized parameters ``p`` written in."""
    b, act = np.array(P.mass_bodies), np.array(P.actuator)
    kp = p["kp"]
    return m.replace(
        body_mass=m.body_mass.at[b].multiply(p["mass_scale"]),
        body_inertia=m.body_inertia.at[b].multiply(p["mass_scale"][:, None]),
        body_ipos=m.body_ipos.at[P.com_body].add(p["com_offset"]),
        geom_friction=m.geom_friction.at[np.array(P.friction_geoms), 0].set(p["friction"]),
        actuator_gainprm=m.actuator_gainprm.at[act, 0].set(kp),
        actuator_biasprm=m.actuator_biasprm.at[act, 1].set(-kp).at[act, 2].set(-p["kd"]),
    )


def _integration_model(m, d):
    """``m`` for ``mjx.implicit`` after ``mjx.forward``: actuators at their force limit contribute no
    velocity derivative, as in MuJoCo's ``mjd_actuator_vel`` (see module docstring)."""
    import jax.numpy as jnp

    f, lo, hi = d.actuator_force, m.actuator_forcerange[:, 0], m.actuator_forcerange[:, 1]
    free = ~(jnp.asarray(m.actuator_forcelimited) & ((f <= lo) | (f >= hi)))
    return m.replace(
        actuator_biasprm=m.actuator_biasprm.at[:, 2].multiply(free),
        actuator_gainprm=m.actuator_gainprm.at[:, 2].multiply(free),
    )


def _contact_outputs(P: _Program, m, d):
    """Foot contact (2,), ground reaction force on each foot (2, 3) [N, world frame], any capsule contact."""
    import jax.numpy as jnp
    from mujoco.mjx._src import support  # pinned mujoco-mjx: the per-contact force decoding lives here

    c = d._impl.contact
    active = c.dist < 0
    force, ids = support.contact_force_dim(m, d, 3)  # all contacts of this model have condim 3
    world = jnp.einsum("ci,cij->cj", force[:, :3], c.frame[ids])  # force of geom1 on geom2
    geom = c.geom[ids]
    floor = P.floor_geom
    feet_force, feet_found = [], []
    for foot in P.foot_geoms:
        on_foot = jnp.isin(geom, np.array(foot))  # (n, 2)
        hit = (on_foot[:, 0] & (geom[:, 1] == floor)) | (on_foot[:, 1] & (geom[:, 0] == floor))
        hit = hit & active[ids]
        sign = jnp.where(on_foot[:, 1], 1.0, -1.0)  # the foot is geom2: the force acts on it as is
        feet_force.append(jnp.sum((hit * sign)[:, None] * world, axis=0))
        feet_found.append(hit.any())
    caps = np.array(P.collision_geoms)
    if len(caps):
        collision = (jnp.isin(c.geom, caps).any(axis=1) & active).any()
    else:
        collision = jnp.zeros((), dtype=bool)
    return jnp.stack(feet_found), jnp.stack(feet_force), collision


def _outputs(P: _Program, d, contacts) -> dict:
    q, v, s = d.qpos, d.qvel, d.sensordata
    B = P.num_points
    found, force, collision = contacts
    return {
        "root_pos": q[0:3],
        "root_quat": q[3:7],
        "root_lin_vel": v[0:3],
        "root_ang_vel": v[3:6],
        "joint_pos": q[np.array(P.joint_qpos)],
        "joint_vel": v[np.array(P.joint_qvel)],
        "body_pos": s[np.array(P.body_pos)].reshape(B, 3),
        "body_quat": s[np.array(P.body_quat)].reshape(B, 4),
        "body_lin_vel": s[np.array(P.body_lin_vel)].reshape(B, 3),
        "body_ang_vel": s[np.array(P.body_ang_vel)].reshape(B, 3),
        "joint_torque": s[np.array(P.joint_torque)],
        "foot_contact": found,
        "foot_force": force,
        "collision": collision,
    }


@functools.cache
def _programs():
    """The jitted batch functions, built once per process (their cache is keyed by model and program)."""
    import jax
    import jax.numpy as jnp

    _, mjx = import_mjx()

    # float32 matmuls at full precision: on recent GPUs JAX's default would use TF32 (10-bit mantissa).
    full = functools.partial(jax.default_matmul_precision, "highest")

    def step_world(P, m, p, d, targets, last):
        with full():
            return _step_world(P, m, p, d, targets, last)

    def _step_world(P, m, p, d, targets, last):
        m = _world_model(P, m, p)
        act = np.array(P.actuator)

        def substep(k, d):
            u = jnp.where(k < p["delay"], last, targets)  # control delay in physics steps
            d = mjx.forward(m, d.replace(ctrl=d.ctrl.at[act].set(u)))
            return mjx.implicit(_integration_model(m, d), d)  # = mjx.step, with MuJoCo's clamped-force rule

        d = jax.lax.fori_loop(0, P.decimation, substep, d)
        return d, _outputs(P, d, _contact_outputs(P, m, d))

    def reset_world(P, m, p, d, out, last, do, qpos, qvel):
        with full():
            return _reset_world(P, m, p, d, out, last, do, qpos, qvel)

    def _reset_world(P, m, p, d, out, last, do, qpos, qvel):
        mw = _world_model(P, m, p)
        act, jq, jv = np.array(P.actuator), np.array(P.joint_qpos), np.array(P.joint_qvel)
        quat = qpos[3:7] / jnp.linalg.norm(qpos[3:7])
        qpos = qpos.at[3:7].set(quat)
        new = d.replace(
            qpos=qpos,
            qvel=qvel,
            ctrl=d.ctrl.at[act].set(qpos[jq]),
            time=jnp.zeros_like(d.time),
            qacc_warmstart=jnp.zeros_like(d.qacc_warmstart),
        )
        new = mjx.kinematics(mw, new)
        new = mjx.com_pos(mw, new)
        new = mjx.com_vel(mw, new)
        new = mjx.sensor_pos(mw, new)
        new = mjx.sensor_vel(mw, new)
        # The position actuators' force at ctrl = q: -kd qdot, within the force range (as mj_forward has it).
        gain, bias = mw.actuator_gainprm[act], mw.actuator_biasprm[act]
        tau = gain[:, 0] * qpos[jq] + bias[:, 0] + bias[:, 1] * qpos[jq] + bias[:, 2] * qvel[jv]
        lo, hi = mw.actuator_forcerange[act, 0], mw.actuator_forcerange[act, 1]
        tau = jnp.clip(tau, lo, hi)
        new = new.replace(sensordata=new.sensordata.at[np.array(P.joint_torque)].set(tau))
        zeros = (jnp.zeros(2, dtype=bool), jnp.zeros((2, 3), dtype=out["foot_force"].dtype), jnp.zeros((), bool))
        new_out = _outputs(P, new, zeros)
        pick = functools.partial(jnp.where, do)
        d = jax.tree.map(pick, new, d)
        out = jax.tree.map(pick, new_out, out)
        return d, out, pick(qpos[jq], last)

    def push_world(d, out, dv):
        return d.replace(qvel=d.qvel.at[0:3].add(dv)), {**out, "root_lin_vel": out["root_lin_vel"] + dv}

    axes_p = 0
    step = jax.jit(jax.vmap(step_world, in_axes=(None, None, axes_p, 0, 0, 0)), static_argnums=0)
    reset = jax.jit(jax.vmap(reset_world, in_axes=(None, None, axes_p, 0, 0, 0, 0, 0, 0)), static_argnums=0)
    push = jax.jit(jax.vmap(push_world))
    return step, reset, push


class MjxSim(BatchSim):
    """``BatchSim`` on MJX (see module docstring).

    Args:
        robot: the G1 (``actuator="position"``).
        num_worlds: N.
        decimation: physics steps per control step.
        randomization: per-world domain randomization (None: nominal model everywhere).
        seed: seed of the randomization generator (the CPU backend draws the same parameters).
        device: a JAX device or a torch-style string (``cpu``, ``cuda``, ``cuda:K``; None: JAX's default).
        iterations, ls_iterations: constraint-solver and line-search caps of the MJX model.
    """

    def __init__(
        self,
        robot: Robot,
        num_worlds: int,
        *,
        decimation: int = 4,
        randomization: DomainRandConfig | None = None,
        seed: int = 0,
        device=None,
        iterations: int = 6,
        ls_iterations: int = 8,
    ) -> None:
        if robot.config.actuator != "position":
            raise RpgkitError(f"MjxSim needs actuator='position' (PD in the step), got {robot.config.actuator!r}")
        if num_worlds < 1 or decimation < 1:
            raise RpgkitError(f"num_worlds and decimation must be >= 1, got {num_worlds}, {decimation}")
        jax, mjx = import_mjx()
        self._jax = jax
        self.robot = robot
        self.num_worlds, self.num_joints, self.decimation = num_worlds, robot.num_joints, decimation
        self.nominal, self.layout = build_sim_model(robot, contact_sensors=False)
        if self.nominal.opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
            raise RpgkitError("MjxSim steps the implicitfast integrator of rpgkit.robot's model")
        self.nominal.opt.iterations, self.nominal.opt.ls_iterations = iterations, ls_iterations
        self.sim_dt = float(self.nominal.opt.timestep)
        self.rand_cfg = randomization if randomization is not None else DomainRandConfig(enabled=False)
        self.rng = np.random.default_rng(seed)
        self.params = WorldParams.nominal(num_worlds, self.num_joints)
        self.device = device if device is not None and not isinstance(device, str) else jax_device(device)

        m, L = self.nominal, self.layout
        name2id = functools.partial(mujoco.mj_name2id, m, mujoco.mjtObj.mjOBJ_BODY)
        q0, v0 = L.qpos.start, L.qvel.start
        self._program = _Program(
            decimation=decimation,
            actuator=tuple(int(i) for i in L.actuator),
            joint_qpos=tuple(int(i) for i in L.joint_qpos - q0),
            joint_qvel=tuple(int(i) for i in L.joint_qvel - v0),
            body_pos=tuple(int(i) for i in L.body_pos.ravel()),
            body_quat=tuple(int(i) for i in L.body_quat.ravel()),
            body_lin_vel=tuple(int(i) for i in L.body_lin_vel.ravel()),
            body_ang_vel=tuple(int(i) for i in L.body_ang_vel.ravel()),
            joint_torque=tuple(int(i) for i in L.joint_torque),
            mass_bodies=tuple(name2id(n) for n in MASS_RANDOMIZED_LINKS),
            com_body=name2id(COM_RANDOMIZED_LINK),
            friction_geoms=tuple(int(i) for i in np.concatenate([L.foot_geoms.ravel(), [L.floor_geom]])),
            foot_geoms=tuple(tuple(int(i) for i in f) for f in L.foot_geoms),
            floor_geom=int(L.floor_geom),
            collision_geoms=tuple(int(i) for i in L.collision_geoms),
            num_points=L.body_pos.shape[0],
        )
        self._kp = np.asarray(robot.kp, dtype=np.float64)
        self._kd = np.asarray(robot.kd, dtype=np.float64)
        self._step, self._reset, self._push = _programs()
        self._model = mjx.put_model(m, device=self.device)
        # Batch on the host: eager JAX ops would compile one tiny program per field.
        d0 = mjx.make_data(self._model, device=jax.devices("cpu")[0])
        batched = jax.tree.map(lambda x: np.repeat(np.asarray(x)[None], num_worlds, 0), d0)
        self._data = jax.device_put(batched, self.device)
        N, J = num_worlds, self.num_joints
        f = self._float
        zeros = lambda *s, dt=f: jax.device_put(np.zeros((N, *s), dtype=dt), self.device)  # noqa: E731
        B = self._program.num_points
        self._out = {
            "root_pos": zeros(3), "root_quat": zeros(4), "root_lin_vel": zeros(3), "root_ang_vel": zeros(3),
            "joint_pos": zeros(J), "joint_vel": zeros(J), "body_pos": zeros(B, 3), "body_quat": zeros(B, 4),
            "body_lin_vel": zeros(B, 3), "body_ang_vel": zeros(B, 3), "joint_torque": zeros(J),
            "foot_contact": zeros(2, dt=bool), "foot_force": zeros(2, 3), "collision": zeros(dt=bool),
        }
        self._last = self._put(np.tile(robot.default_joint_pos, (N, 1)))
        self._upload_params()
        all_ids = np.arange(N)
        self.randomize(all_ids)
        q = np.tile(default_qpos(robot), (N, 1))
        self._set_qpos_qvel(all_ids, q, np.zeros((N, m.nv)))

    # --- host <-> device ---
    @property
    def _float(self):
        return np.float64 if self._jax.config.jax_enable_x64 else np.float32

    def _put(self, x, dtype=None):
        return self._jax.device_put(np.asarray(x, dtype=dtype or self._float), self.device)

    def _to_device(self, x):
        """A (N, J) float input: torch tensors and JAX arrays cross by DLPack, numpy by a transfer."""
        jnp = self._jax.numpy
        if hasattr(x, "__dlpack__") and not isinstance(x, np.ndarray):
            if hasattr(x, "detach"):
                x = x.detach().contiguous()
            x = jnp.from_dlpack(x)
            x = x if x.devices() == {self.device} else self._jax.device_put(x, self.device)
            return x.astype(self._float)
        return self._put(x)

    def _upload_params(self) -> None:
        p = self.params
        self._params = {
            "mass_scale": self._put(p.mass_scale),
            "com_offset": self._put(p.com_offset),
            "friction": self._put(p.friction),
            "kp": self._put(self._kp * p.kp_scale),
            "kd": self._put(self._kd * p.kd_scale),
            "delay": self._put(p.ctrl_delay, np.int32),
        }

    # --- stepping ---
    def step(self, joint_targets) -> None:
        if tuple(joint_targets.shape) != (self.num_worlds, self.num_joints):
            raise RpgkitError(
                f"step: joint_targets must be ({self.num_worlds}, {self.num_joints}), got {tuple(joint_targets.shape)}"
            )
        targets = self._to_device(joint_targets)
        self._data, self._out = self._step(self._program, self._model, self._params, self._data, targets, self._last)
        self._last = targets

    # --- resets / perturbations ---
    def set_state(self, ids, root_pos, root_quat, root_lin_vel, root_ang_vel, joint_pos, joint_vel) -> None:
        ids = np.asarray(ids, dtype=int)
        if len(ids) == 0:
            return
        m, P = self.nominal, self._program
        qpos = np.zeros((len(ids), m.nq))
        qvel = np.zeros((len(ids), m.nv))
        qpos[:, 0:3], qpos[:, 3:7] = root_pos, root_quat
        qvel[:, 0:3], qvel[:, 3:6] = root_lin_vel, root_ang_vel
        qpos[:, list(P.joint_qpos)] = joint_pos
        qvel[:, list(P.joint_qvel)] = joint_vel
        self._set_qpos_qvel(ids, qpos, qvel)

    def _set_qpos_qvel(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        N, m = self.num_worlds, self.nominal
        do = np.zeros(N, dtype=bool)
        do[ids] = True
        full_q = np.tile(default_qpos(self.robot), (N, 1))  # placeholders for the untouched worlds
        full_v = np.zeros((N, m.nv))
        full_q[ids], full_v[ids] = qpos, qvel
        self._data, self._out, self._last = self._reset(
            self._program, self._model, self._params, self._data, self._out, self._last,
            self._put(do, bool), self._put(full_q), self._put(full_v),
        )

    def randomize(self, ids: np.ndarray) -> None:
        if not self.rand_cfg.enabled:
            return
        ids = np.asarray(ids, dtype=int)
        self.params.sample_into(ids, self.rand_cfg, self.rng)
        self._upload_params()

    def push(self, ids: np.ndarray, lin_vel: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=int)
        dv = np.zeros((self.num_worlds, 3))
        np.add.at(dv, ids, np.asarray(lin_vel, dtype=np.float64))
        self._data, self._out = self._push(self._data, self._out, self._put(dv))

    def close(self) -> None:
        pass

    # --- state (jax.Array, device-resident) ---
    @property
    def qpos(self):
        return self._data.qpos

    @property
    def qvel(self):
        return self._data.qvel

    def _o(name: str):  # noqa: N805 - builds the read-only state properties
        return property(lambda self: self._out[name], doc=f"(N, ...) {name} (see BatchSim)")

    root_pos = _o("root_pos")
    root_quat = _o("root_quat")
    root_lin_vel = _o("root_lin_vel")
    root_ang_vel = _o("root_ang_vel")
    joint_pos = _o("joint_pos")
    joint_vel = _o("joint_vel")
    body_pos = _o("body_pos")
    body_quat = _o("body_quat")
    body_lin_vel = _o("body_lin_vel")
    body_ang_vel = _o("body_ang_vel")
    joint_torque = _o("joint_torque")
    foot_contact = _o("foot_contact")
    foot_force = _o("foot_force")
    collision = _o("collision")
    del _o
