"""The training model of the G1: the robot's ``MjSpec`` without visual meshes, plus the sensors the
tracking env reads every control step (so a whole batch comes back from one ``mujoco.rollout`` call).

Sensors added (all in the world frame unless noted), in this order:

* ``track_<name>`` framepos (3), framequat (4, wxyz), framelinvel (3), frameangvel (3) for the 27
  tracked points (24 bodies + hands + head),
* ``<joint>_torque``: actuator force (1 each, N m) in policy joint order,
* ``<foot>_contact``: foot/floor contact, ``found`` (1) + net force (3, world frame, N),
* ``<capsule>_touch``: number of contacts of each self-collision capsule (only with ``self_collision``).

The contact sensors (last two) can be left out (``contact_sensors=False``): MJX implements neither the
body-vs-geom matching nor the net-force reduction of the foot sensors, so its backend derives foot
contact, ground reaction and collisions from the contact list itself (``rpgkit.sim.mjx_backend``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from rpgkit.robot import Robot, g1

_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True)
class SimLayout:
    """Where each quantity lives in the full-physics state vector and in ``sensordata``.

    All index arrays are in the robot's policy order (joints) or ``tracked_point_names`` order.
    """

    nstate: int
    nsensordata: int
    qpos: slice  # the whole qpos inside the state vector
    qvel: slice
    joint_qpos: np.ndarray  # (J,) state-vector indices of the joint angles
    joint_qvel: np.ndarray  # (J,)
    actuator: np.ndarray  # (J,) actuator ids in policy order
    body_pos: np.ndarray  # (27, 3) sensordata indices
    body_quat: np.ndarray  # (27, 4)
    body_lin_vel: np.ndarray  # (27, 3)
    body_ang_vel: np.ndarray  # (27, 3)
    joint_torque: np.ndarray  # (J,)
    foot_found: np.ndarray  # (2,)
    foot_force: np.ndarray  # (2, 3)
    collision: np.ndarray  # (C,) may be empty
    body_ids: np.ndarray  # (24,) body ids of ``Robot.body_names``
    foot_geoms: np.ndarray  # (2, 4) foot sphere geom ids
    floor_geom: int
    collision_geoms: np.ndarray  # (C,) self-collision capsule geom ids (may be empty)


def build_sim_model(robot: Robot, contact_sensors: bool = True) -> tuple[mujoco.MjModel, SimLayout]:
    """Compile the training model of ``robot`` and describe where to read its state and sensors.

    Without ``contact_sensors`` the foot and capsule contact sensors are not added (``foot_found``,
    ``foot_force`` and ``collision`` of the layout are then empty); the physics is the same.
    """
    spec = robot.spec()
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)  # visual only; per-world model copies stay small
    for mesh in list(spec.meshes):
        spec.delete(mesh)

    names: list[str] = []

    def add(name: str, type_, objtype, objname: str, **kw) -> None:
        s = spec.add_sensor(name=name, type=type_, objtype=objtype, objname=objname, **kw)
        names.append(s.name)

    site = mujoco.mjtObj.mjOBJ_SITE
    for n in robot.tracked_point_names:
        add(f"track_{n}_pos", mujoco.mjtSensor.mjSENS_FRAMEPOS, site, f"track_{n}")
        add(f"track_{n}_quat", mujoco.mjtSensor.mjSENS_FRAMEQUAT, site, f"track_{n}")
        add(f"track_{n}_linvel", mujoco.mjtSensor.mjSENS_FRAMELINVEL, site, f"track_{n}")
        add(f"track_{n}_angvel", mujoco.mjtSensor.mjSENS_FRAMEANGVEL, site, f"track_{n}")
    for j in robot.joint_names:
        add(
            f"{j}_torque",
            mujoco.mjtSensor.mjSENS_ACTUATORFRC,
            mujoco.mjtObj.mjOBJ_ACTUATOR,
            j.removesuffix("_joint"),
        )
    for foot in g1.FEET_BODY_NAMES if contact_sensors else ():
        s = spec.add_sensor(
            name=f"{foot}_contact",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_XBODY,
            objname=foot,
            reftype=mujoco.mjtObj.mjOBJ_GEOM,
            refname="floor",
        )
        # intprm = (data bits: found|force, reduce: netforce (world frame), num slots: 1)
        s.intprm[0], s.intprm[1], s.intprm[2] = 1 | 2, 3, 1
        names.append(s.name)
    capsules = [g.name for g in spec.geoms if g.name.endswith("_collision")]
    for c in capsules if contact_sensors else ():
        s = spec.add_sensor(
            name=f"{c}_touch",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_GEOM,
            objname=c,
        )
        s.intprm[0], s.intprm[1], s.intprm[2] = 1, 0, 1  # found only
        names.append(s.name)

    m = spec.compile()
    adr = {
        n: (int(m.sensor_adr[i]), int(m.sensor_dim[i]))
        for i, n in enumerate(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, k) for k in range(m.nsensor))
    }

    def rng(name: str) -> np.ndarray:
        a, d = adr[name]
        return np.arange(a, a + d)

    tp = robot.tracked_point_names
    idx = robot.mj_indices(m)
    contact = np.stack([rng(f"{f}_contact") for f in g1.FEET_BODY_NAMES]) if contact_sensors else None  # (2, 4)
    # State vector (mjSTATE_FULLPHYSICS): time, qpos, qvel, act, ...
    q0 = 1
    layout = SimLayout(
        nstate=mujoco.mj_stateSize(m, _STATE_SPEC),
        nsensordata=m.nsensordata,
        qpos=slice(q0, q0 + m.nq),
        qvel=slice(q0 + m.nq, q0 + m.nq + m.nv),
        joint_qpos=q0 + idx.qpos,
        joint_qvel=q0 + m.nq + idx.qvel,
        actuator=idx.actuator,
        body_pos=np.stack([rng(f"track_{n}_pos") for n in tp]),
        body_quat=np.stack([rng(f"track_{n}_quat") for n in tp]),
        body_lin_vel=np.stack([rng(f"track_{n}_linvel") for n in tp]),
        body_ang_vel=np.stack([rng(f"track_{n}_angvel") for n in tp]),
        joint_torque=np.concatenate([rng(f"{j}_torque") for j in robot.joint_names]),
        foot_found=contact[:, 0] if contact_sensors else np.zeros(0, dtype=int),
        foot_force=contact[:, 1:4] if contact_sensors else np.zeros((0, 3), dtype=int),
        collision=np.array([adr[f"{c}_touch"][0] for c in capsules] if contact_sensors else [], dtype=int),
        body_ids=idx.body,
        foot_geoms=idx.foot_geoms,
        floor_geom=mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        collision_geoms=np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, c) for c in capsules], dtype=int),
    )
    return m, layout
