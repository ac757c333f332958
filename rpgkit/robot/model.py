"""The G1 as a simulation model (MuJoCo ``MjSpec``/``MjModel``) and as a Pinocchio model.

Both are built from the URDF and meshes that the PyPI package ``example-robot-data`` installs; nothing
is copied into the repository or downloaded. The MuJoCo model gets a floating base, a floor, per-joint
armature/damping, effort-limited actuators, primitive foot collision (meshes stay visual only),
optional self-collision capsules, IMU sensors on pelvis and torso and one site per tracked point.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.robot import g1

ACTUATOR_MODES = ("position", "motor")


def example_robot_data_dir() -> Path:
    """Folder ``.../share/example-robot-data/robots/g1_description`` of the installed package."""
    import sysconfig

    candidates = []
    for key in ("purelib", "platlib", "data"):
        base = Path(sysconfig.get_paths()[key])
        candidates += [base / "cmeel.prefix/share/example-robot-data/robots/g1_description",
                       base / "share/example-robot-data/robots/g1_description"]
    for c in candidates:
        if (c / "urdf/g1_29dof_rev_1_0.urdf").is_file():
            return c
    raise RpgkitError(
        "the G1 URDF of example-robot-data was not found (looked in "
        f"{[str(c) for c in candidates]}); install it with `pip install example-robot-data==6.0.0`"
    )


def g1_urdf_path() -> Path:
    return example_robot_data_dir() / "urdf/g1_29dof_rev_1_0.urdf"


@dataclass(frozen=True)
class RobotConfig:
    """How to build the G1.

    Attributes:
        variant: ``g1_23dof`` (wrists locked, ASAP/PBHC) or ``g1_29dof``.
        gains: PD gain preset name (``asap`` or ``pbhc``).
        default_pose: default standing pose preset (``asap``: arms 0; ``pbhc``: arms bent).
        actuator: ``position`` = PD evaluated by MuJoCo at the sim rate (ctrl is the target angle, rad);
            ``motor`` = torque actuators (ctrl in N m) for runners that close their own PD loop.
        sim_dt: physics time step [s].
        self_collision: add capsules for arms/torso/legs that collide with each other.
        joint_damping: passive joint damping [N m s/rad].
        frictionloss: joint dry friction [N m].
    """

    variant: str = "g1_23dof"
    gains: str = "asap"
    default_pose: str = "asap"
    actuator: str = "position"
    sim_dt: float = 0.005
    self_collision: bool = False
    joint_damping: float = 0.001
    frictionloss: float = 0.0

    def __post_init__(self) -> None:
        g1.check_variant(self.variant)
        if self.gains not in g1.GAIN_PRESETS:
            raise RpgkitError(f"unknown gain preset {self.gains!r}; valid presets: {sorted(g1.GAIN_PRESETS)}")
        if self.default_pose not in g1.DEFAULT_POSE_PRESETS:
            raise RpgkitError(
                f"unknown default pose preset {self.default_pose!r}; "
                f"valid presets: {sorted(g1.DEFAULT_POSE_PRESETS)}"
            )
        if self.actuator not in ACTUATOR_MODES:
            raise RpgkitError(f"unknown actuator mode {self.actuator!r}; valid modes: {list(ACTUATOR_MODES)}")
        if not 0 < self.sim_dt <= 0.02:
            raise RpgkitError(f"sim_dt must be in (0, 0.02] s, got {self.sim_dt}")


@dataclass(frozen=True)
class Robot:
    """The G1 of one variant: names, limits and gains in policy joint order, plus model builders.

    Arrays are in the policy joint order ``joint_names`` (ASAP/PBHC order). Units: rad, rad/s, N m.
    """

    config: RobotConfig
    joint_names: tuple[str, ...]
    body_names: tuple[str, ...]  # the 24 rigid bodies
    tracked_point_names: tuple[str, ...]  # 27 = 24 bodies + hands + head
    kp: np.ndarray
    kd: np.ndarray
    effort_limit: np.ndarray
    velocity_limit: np.ndarray
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    armature: np.ndarray
    default_joint_pos: np.ndarray
    action_scale: float = g1.ACTION_SCALE
    default_root_height: float = g1.DEFAULT_ROOT_HEIGHT
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def variant(self) -> str:
        return self.config.variant

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def lower_body_joint_ids(self) -> np.ndarray:
        """Legs + waist (15 on the 23-DOF robot)."""
        return np.array([i for i, n in enumerate(self.joint_names) if "shoulder" not in n
                         and "elbow" not in n and "wrist" not in n])

    @property
    def upper_body_joint_ids(self) -> np.ndarray:
        """Arms (8 on the 23-DOF robot, 14 with wrists)."""
        lower = set(self.lower_body_joint_ids.tolist())
        return np.array([i for i in range(self.num_joints) if i not in lower])

    def joint_index(self, name: str) -> int:
        if name not in self.joint_names:
            raise RpgkitError(f"unknown joint {name!r} for {self.variant}; valid joints: {list(self.joint_names)}")
        return self.joint_names.index(name)

    def spec(self) -> mujoco.MjSpec:
        """A fresh, editable ``MjSpec`` (scene with floor and light)."""
        return build_spec(self)

    @property
    def mj_model(self) -> mujoco.MjModel:
        """The compiled model (cached; copy it before editing per-world parameters)."""
        if "mj_model" not in self._cache:
            self._cache["mj_model"] = self.spec().compile()
        return self._cache["mj_model"]

    def mj_indices(self, model: mujoco.MjModel | None = None) -> MjIndices:
        return MjIndices.of(self, model if model is not None else self.mj_model)

    @property
    def pin_model(self):
        """Pinocchio model with a free-flyer root (wrists locked at 0 for the 23-DOF variant)."""
        if "pin_model" not in self._cache:
            from rpgkit.robot.pinocchio_model import build_pinocchio_model

            self._cache["pin_model"] = build_pinocchio_model(self)
        return self._cache["pin_model"]


def load_robot(variant: str = "g1_23dof", **overrides) -> Robot:
    """Build the G1 description for ``variant`` (``g1_23dof`` or ``g1_29dof``)."""
    return _load_robot(RobotConfig(variant=variant, **overrides))


@functools.lru_cache(maxsize=16)
def _load_robot(cfg: RobotConfig) -> Robot:
    names = g1.joint_names(cfg.variant)
    kp, kd = g1.gains(cfg.gains, names)
    lower, upper = _urdf_limits(names)
    return Robot(
        config=cfg,
        joint_names=names,
        body_names=g1.BODY_NAMES_24,
        tracked_point_names=g1.TRACKED_POINT_NAMES,
        kp=kp,
        kd=kd,
        effort_limit=g1.effort_limit(names),
        velocity_limit=g1.velocity_limit(names),
        joint_lower=lower,
        joint_upper=upper,
        armature=g1.armature(names),
        default_joint_pos=g1.default_pose(cfg.default_pose, names),
    )


def _urdf_limits(names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    import xml.etree.ElementTree as ET

    root = ET.parse(g1_urdf_path()).getroot()
    lim = {}
    for j in root.iter("joint"):
        el = j.find("limit")
        if el is not None and j.get("type") == "revolute":
            lim[j.get("name")] = (float(el.get("lower")), float(el.get("upper")))
    return np.array([lim[n][0] for n in names]), np.array([lim[n][1] for n in names])


# Foot contact points of the URDF (ankle_roll frame, m): heel and toe corners.
_FOOT_POINTS = ((-0.05, 0.025, -0.03), (-0.05, -0.025, -0.03), (0.12, 0.03, -0.03), (0.12, -0.03, -0.03))
FOOT_SPHERE_RADIUS = 0.005
# Self-collision capsules: body -> (fromto in the body frame, radius).
_CAPSULES = {
    "torso_link": ((0.0, 0.0, 0.05, 0.0, 0.0, 0.30), 0.10),
    "pelvis": ((0.0, -0.06, -0.05, 0.0, 0.06, -0.05), 0.07),
    "left_shoulder_yaw_link": ((0.0, 0.0, 0.0, 0.0, 0.0, -0.08), 0.035),
    "right_shoulder_yaw_link": ((0.0, 0.0, 0.0, 0.0, 0.0, -0.08), 0.035),
    "left_elbow_link": ((0.0, 0.0, 0.0, 0.22, 0.0, 0.0), 0.035),
    "right_elbow_link": ((0.0, 0.0, 0.0, 0.22, 0.0, 0.0), 0.035),
    "left_hip_yaw_link": ((0.0, 0.0, 0.0, 0.0, 0.0, -0.12), 0.055),
    "right_hip_yaw_link": ((0.0, 0.0, 0.0, 0.0, 0.0, -0.12), 0.055),
    "left_knee_link": ((0.0, 0.0, 0.0, 0.0, 0.0, -0.25), 0.045),
    "right_knee_link": ((0.0, 0.0, 0.0, 0.0, 0.0, -0.25), 0.045),
}
# contype/conaffinity bits: floor=1, feet=2, self-collision capsules=4.
_FLOOR_BIT, _FOOT_BIT, _SELF_BIT = 1, 2, 4


def build_spec(robot: Robot) -> mujoco.MjSpec:
    cfg = robot.config
    urdf = g1_urdf_path().read_text()
    meshdir = example_robot_data_dir() / "meshes"
    # MuJoCo's URDF parser reads a <mujoco><compiler/></mujoco> block: keep visuals, fuse fixed links.
    urdf = urdf.replace(
        "<robot name=\"g1_29dof_rev_1_0\">",
        f"<robot name=\"g1\"><mujoco><compiler meshdir=\"{meshdir}\" discardvisual=\"false\" "
        "fusestatic=\"true\" strippath=\"true\" balanceinertia=\"true\"/></mujoco>",
        1,
    )
    spec = mujoco.MjSpec.from_string(urdf)
    spec.modelname = cfg.variant
    spec.option.timestep = cfg.sim_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.compiler.degree = False

    # Meshes: visual only. The URDF's own collision geoms (meshes, tiny foot spheres) are dropped.
    for geom in list(spec.geoms):
        if geom.contype or geom.conaffinity:
            spec.delete(geom)
            continue
        geom.group = 2
        geom.density = 0

    pelvis = spec.body("pelvis")
    pelvis.pos = [0.0, 0.0, robot.default_root_height]
    pelvis.add_freejoint(name="floating_base_joint")

    # Lock wrists for the 23-DOF robot: remove their joints, then fuse the wrist bodies into the elbows.
    if cfg.variant == "g1_23dof":
        for name in g1.WRIST_JOINT_NAMES:
            spec.delete(spec.joint(name))

    for i, name in enumerate(robot.joint_names):
        j = spec.joint(name)
        j.armature = float(robot.armature[i])
        j.damping = [cfg.joint_damping, 0.0, 0.0]
        j.frictionloss = cfg.frictionloss
        j.range = [float(robot.joint_lower[i]), float(robot.joint_upper[i])]
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.actfrcrange = [-float(robot.effort_limit[i]), float(robot.effort_limit[i])]
        act = spec.add_actuator(name=name.removesuffix("_joint"), target=name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = j.actfrcrange
        if cfg.actuator == "position":
            # tau = kp (ctrl - q) - kd qdot, clipped to the effort limit by forcerange.
            kp, kd = float(robot.kp[i]), float(robot.kd[i])
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.gainprm[0] = kp
            act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            act.biasprm[:3] = [0.0, -kp, -kd]
            act.ctrlrange = j.range
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        else:
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.gainprm[0] = 1.0
            act.biastype = mujoco.mjtBias.mjBIAS_NONE
            act.ctrlrange = j.actfrcrange
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE

    # Feet: four small spheres per foot at the URDF's sole corners.
    for foot in g1.FEET_BODY_NAMES:
        body = spec.body(foot)
        for k, p in enumerate(_FOOT_POINTS):
            body.add_geom(
                name=f"{foot.removesuffix('_link')}_contact{k}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[FOOT_SPHERE_RADIUS, 0, 0], pos=list(p), contype=_FOOT_BIT, conaffinity=_FLOOR_BIT,
                condim=3, friction=[1.0, 0.005, 0.0001], group=3, rgba=[0.9, 0.3, 0.3, 1], density=0,
            )
    if cfg.self_collision:
        for bname, (fromto, radius) in _CAPSULES.items():
            spec.body(bname).add_geom(
                name=f"{bname}_collision", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=list(fromto),
                size=[radius, 0, 0], contype=_SELF_BIT, conaffinity=_SELF_BIT | _FLOOR_BIT, group=3,
                density=0, rgba=[0.3, 0.6, 0.9, 0.3],
            )
        # Neighbouring links always touch; the torso/pelvis pair overlaps by design.
        for a, b in (("torso_link", "pelvis"), ("left_hip_yaw_link", "pelvis"), ("right_hip_yaw_link", "pelvis"),
                     ("left_knee_link", "left_hip_yaw_link"), ("right_knee_link", "right_hip_yaw_link"),
                     ("left_shoulder_yaw_link", "torso_link"), ("right_shoulder_yaw_link", "torso_link"),
                     ("left_elbow_link", "left_shoulder_yaw_link"),
                     ("right_elbow_link", "right_shoulder_yaw_link")):
            spec.add_exclude(bodyname1=a, bodyname2=b)

    # IMUs (URDF imu_in_pelvis / imu_in_torso frames) and one site per tracked point.
    for body, pos, tag in (("pelvis", (0.04525, 0.0, -0.08339), "pelvis"),
                           ("torso_link", (-0.03959, -0.00224, 0.14792), "torso")):
        spec.body(body).add_site(name=f"imu_{tag}", pos=list(pos), group=4)
        spec.add_sensor(name=f"{tag}_gyro", type=mujoco.mjtSensor.mjSENS_GYRO,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"imu_{tag}")
        spec.add_sensor(name=f"{tag}_accelerometer", type=mujoco.mjtSensor.mjSENS_ACCELEROMETER,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"imu_{tag}")
        spec.add_sensor(name=f"{tag}_quat", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"imu_{tag}")
    for name in robot.tracked_point_names:
        parent, offset = g1.EXTENDED_BODIES.get(name, (name, (0.0, 0.0, 0.0)))
        spec.body(parent).add_site(name=f"track_{name}", pos=list(offset), group=5, size=[0.02, 0, 0])

    _add_scene(spec)
    spec.add_key(name="default", qpos=default_qpos(robot).tolist())
    return spec


def _add_scene(spec: mujoco.MjSpec) -> None:
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=300, height=300,
                           rgb1=[0.2, 0.3, 0.4], rgb2=[0.1, 0.2, 0.3])
    mat = spec.add_material(name="grid", texrepeat=[8, 8], reflectance=0.1)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            material="grid", contype=_FLOOR_BIT, conaffinity=_FOOT_BIT | _SELF_BIT,
                            condim=3, friction=[1.0, 0.005, 0.0001])
    spec.worldbody.add_light(name="sun", pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             diffuse=[0.6, 0.6, 0.6])
    spec.worldbody.add_camera(name="side", pos=[0.0, -3.0, 1.0], xyaxes=[1, 0, 0, 0, 0.3, 1])


def default_qpos(robot: Robot) -> np.ndarray:
    """MuJoCo qpos of the default standing pose: root at ``default_root_height``, quat wxyz."""
    return np.concatenate([[0.0, 0.0, robot.default_root_height, 1.0, 0.0, 0.0, 0.0], robot.default_joint_pos])


@dataclass(frozen=True)
class MjIndices:
    """Addresses in a compiled model, in the robot's policy order."""

    qpos: np.ndarray  # (J,) qpos address of each joint
    qvel: np.ndarray  # (J,) dof address of each joint
    actuator: np.ndarray  # (J,)
    body: np.ndarray  # (24,) body ids of ``Robot.body_names``
    track_site: np.ndarray  # (27,) site ids of the tracked points
    foot_body: np.ndarray  # (2,)
    foot_geoms: np.ndarray  # (2, 4)

    @staticmethod
    def of(robot: Robot, m: mujoco.MjModel) -> MjIndices:
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
        if min(jid) < 0:
            raise RpgkitError(f"model is missing joints of {robot.variant}")
        aid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n.removesuffix("_joint"))
               for n in robot.joint_names]
        return MjIndices(
            qpos=m.jnt_qposadr[jid].copy(),
            qvel=m.jnt_dofadr[jid].copy(),
            actuator=np.array(aid),
            body=np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in robot.body_names]),
            track_site=np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"track_{n}")
                                 for n in robot.tracked_point_names]),
            foot_body=np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in g1.FEET_BODY_NAMES]),
            foot_geoms=np.array([[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM,
                                                    f"{f.removesuffix('_link')}_contact{k}") for k in range(4)]
                                 for f in g1.FEET_BODY_NAMES]),
        )
