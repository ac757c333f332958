"""The sim2sim runner: MuJoCo at its own rate with an explicit PD torque loop, independent of training.

The physics runs at ``sim_dt`` (default 1 kHz, against the training env's 200 Hz); the policy runs at
its ``control_dt`` (50 Hz). Each physics step the runner itself computes
``tau = kp (q* - q) - kd qdot``, clips it to the effort limits and writes it to MuJoCo torque
actuators, so gains, clipping and rates are exactly what the policy's :class:`ControlSpec` states
(``plant: position`` swaps in the training env's plant, a diagnostic: :class:`Sim2SimConfig`).
Optional perturbations: uniform observation noise, a control delay (the new target takes effect
``control_delay`` seconds after the observation), and a different floor/foot friction; per rollout,
a :class:`~rpgkit.eval.perturb.Perturbation` (``--perturb``: masses, CoM, friction, pushes).

A rollout follows a :class:`Schedule`: skill ``skills[0]`` from t = 0, then each ``(time, skill)``
switch restarts the reference clock on the new skill's clip; the rollout ends when the last skill's
clip ends or the robot falls. The policy is seen only through :class:`~rpgkit.policy.interface.Policy`.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from rpgkit.config_check import check_fields
from rpgkit.errors import RpgkitError
from rpgkit.eval.perturb import PushSchedule
from rpgkit.policy.interface import Policy, PolicyInput
from rpgkit.robot import Robot, load_robot
from rpgkit.sim import PdWorld
from rpgkit.tracking.reference import ReferenceClip

# Uniform noise half-widths at noise level 1 (HumanoidVerse's actor noise scales), physical units.
NOISE_HALF_WIDTH = {"joint_pos": 0.01, "joint_vel": 1.0, "root_ang_vel_b": 0.3, "projected_gravity": 0.2}
INIT_MODES = ("reference", "default")
PLANTS = {"pd": "motor", "position": "position"}  # plant -> the robot's actuator mode


@dataclass(frozen=True)
class Sim2SimConfig:
    """Sim2sim settings.

    Attributes:
        sim_dt: physics step [s] (0.001 = 1 kHz).
        variant: robot variant simulated (``g1_23dof``).
        obs_noise: observation-noise level (0 = none; 1 = HumanoidVerse's training noise, uniform with
            half-widths ``NOISE_HALF_WIDTH``).
        control_delay: delay from observation to applying the new target [s].
        friction: sliding friction coefficient of floor and feet (MuJoCo default 1.0).
        init: ``reference`` (start in the first reference frame, feet put on the floor) or ``default``
            (default pose at the default root height).
        fall_tilt: fall when the horizontal part of the projected gravity exceeds this (0.8 ~ 53 deg tilt).
        fall_height: fall when the pelvis is lower than this [m].
        seed: seed of the observation noise.
        imu_body: body whose orientation and angular velocity the policy sees as ``root_quat``,
            ``projected_gravity`` and ``root_ang_vel_b`` (``pelvis``, as in training; ``torso_link``
            mimics a policy fed from the torso IMU).
        plant: ``pd`` (the runner's explicit PD torque loop at ``sim_dt``, the default) or ``position``
            (MuJoCo's position actuators with the policy's gains, damping integrated implicitly: the
            training env's plant; use ``sim_dt: 0.005`` for its rate too). A diagnostic: it tells a
            plant mismatch from the other sim-to-sim differences.
        ground_reference: shift each reference clip vertically so its supporting foot stands on the
            floor, as ``rpgkit train`` does (clips retargeted for another G1 description float or sink a
            few cm; ASAP's jump_forward clip floats 6.8 cm). Used by :func:`rpgkit.eval.evaluate`.
    """

    sim_dt: float = 0.001
    variant: str = "g1_23dof"
    obs_noise: float = 0.0
    control_delay: float = 0.0
    friction: float = 1.0
    init: str = "reference"
    fall_tilt: float = 0.8
    fall_height: float = 0.35
    seed: int = 0
    imu_body: str = "pelvis"
    ground_reference: bool = True
    plant: str = "pd"

    @staticmethod
    def from_yaml(path, **overrides) -> Sim2SimConfig:
        """Fields from a YAML mapping (e.g. ``sim_dt: 0.002``), then ``overrides`` that are not None."""
        import dataclasses

        import yaml

        path = Path(path)
        if not path.is_file():
            raise RpgkitError(f"{path}: sim2sim config not found")
        try:
            doc = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as exc:
            raise RpgkitError(f"{path}: not valid YAML ({exc})") from None
        valid = [f.name for f in dataclasses.fields(Sim2SimConfig)]
        if not isinstance(doc, dict) or any(k not in valid for k in doc):
            bad = sorted(set(doc) - set(valid)) if isinstance(doc, dict) else doc
            raise RpgkitError(f"{path}: unknown sim2sim fields {bad}; valid fields: {valid}")
        doc = check_fields(str(path), Sim2SimConfig, doc)  # types and ranges from the field hints
        return Sim2SimConfig(**{**doc, **{k: v for k, v in overrides.items() if v is not None}})

    def __post_init__(self) -> None:
        if self.init not in INIT_MODES:
            raise RpgkitError(f"unknown init mode {self.init!r}; valid modes: {list(INIT_MODES)}")
        if self.plant not in PLANTS:
            raise RpgkitError(f"unknown plant {self.plant!r}; valid plants: {list(PLANTS)}")
        if self.control_delay < 0 or self.obs_noise < 0 or self.friction <= 0:
            raise RpgkitError("control_delay and obs_noise must be >= 0 and friction > 0")


@dataclass(frozen=True)
class Schedule:
    """Which skill is commanded when: ``skills[0]`` from t = 0, ``skills[i]`` from ``switch_times[i-1]`` [s]."""

    skills: tuple[int, ...]
    switch_times: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if len(self.switch_times) != len(self.skills) - 1:
            raise RpgkitError(f"schedule: {len(self.skills)} skills need {len(self.skills) - 1} switch times")
        if any(b <= a for a, b in zip((0.0, *self.switch_times), self.switch_times, strict=False)):
            raise RpgkitError(f"schedule: switch times must increase from 0, got {self.switch_times}")

    def skill_at(self, t: float) -> tuple[int, float, int]:
        """(skill, its start time, segment index) at time ``t``."""
        seg = int(np.searchsorted(np.asarray(self.switch_times), t, side="right"))
        start = 0.0 if seg == 0 else self.switch_times[seg - 1]
        return self.skills[seg], start, seg


@dataclass
class Rollout:
    """A recorded rollout, one row per control step, robot state and reference at the same instant.

    Arrays (S = control steps): ``time (S,)`` [s]; ``skill (S,)``; ``joint_pos/joint_vel (S,J)``;
    ``root_pos (S,3)``; ``root_quat (S,4)`` wxyz; ``root_lin_vel_w/root_ang_vel_w (S,3)``;
    ``body_pos_w (S,27,3)``; ``action/joint_target (S,J)``; ``torque (S,J)`` (mean over the step)
    and the reference ``ref_*`` counterparts. ``gate_weights (S,2N)`` when the policy reports them.
    """

    control_dt: float
    sim_dt: float
    schedule: Schedule
    fell: bool
    fall_time: float | None
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    skill_names: tuple[str, ...] = ()

    def __getattr__(self, name: str) -> np.ndarray:
        """Recorded arrays read as attributes too: ``rollout.joint_pos`` is ``rollout.arrays["joint_pos"]``."""
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    @property
    def num_steps(self) -> int:
        return int(self.arrays["time"].shape[0])

    @property
    def switch_steps(self) -> list[int]:
        """Control-step index of each switch that happened before the rollout ended."""
        t = self.arrays["time"]
        return [int(np.searchsorted(t, ts - 1e-9)) for ts in self.schedule.switch_times if ts <= t[-1] + 1e-9]


class Sim2SimRunner:
    """Steps one :class:`~rpgkit.sim.PdWorld` for a policy over a skill schedule; see the module docstring."""

    def __init__(self, clips: list[ReferenceClip], config: Sim2SimConfig = Sim2SimConfig(),
                 robot: Robot | None = None) -> None:
        if not clips:
            raise RpgkitError("the sim2sim runner needs at least one reference clip")
        self.config = config
        self.clips = clips
        if robot is None:
            robot = load_robot(config.variant, actuator=PLANTS[config.plant], sim_dt=config.sim_dt)
        self.world = PdWorld(robot, sim_dt=config.sim_dt, friction=config.friction, imu_body=config.imu_body,
                             control_delay=config.control_delay, fall_tilt=config.fall_tilt,
                             fall_height=config.fall_height)
        self.robot, self.model, self.data, self.idx = robot, self.world.model, self.world.data, self.world.idx
        self._rng = np.random.default_rng(config.seed)

    # -- state ------------------------------------------------------------------------------------
    def _reset(self, clip: ReferenceClip) -> None:
        if self.config.init == "default":
            self.world.reset()
            return
        ref = clip.state(0.0)
        self.world.reset(np.clip(ref.joint_pos, self.robot.joint_lower, self.robot.joint_upper), ref.root_pos,
                         ref.root_quat, joint_vel=ref.joint_vel, root_lin_vel_w=ref.root_lin_vel_w,
                         root_ang_vel_w=ref.root_ang_vel_w)

    def _measure(self, last_action: np.ndarray, skill: int, t_skill: float, clip: ReferenceClip,
                 segment: int) -> PolicyInput:
        meas = self.world.measure()
        if self.config.obs_noise > 0:
            noisy = {k: getattr(meas, k) + self._rng.uniform(-1, 1, getattr(meas, k).shape) * half
                     * self.config.obs_noise for k, half in NOISE_HALF_WIDTH.items()}
            meas = replace(meas, **noisy)
        return PolicyInput.of(meas, time=t_skill, skill=skill, last_action=last_action,
                              reference=clip.state(t_skill), num_skills=len(self.clips), segment=segment,
                              motion=clip.motion)

    # -- rollout ----------------------------------------------------------------------------------
    def run(self, policy: Policy, schedule: Schedule | None = None, recorder=None,
            stop_on_fall: bool = True, seed: int | None = None, perturbation=None) -> Rollout:
        """Run ``policy`` over ``schedule`` (default: skill 0 alone) and record every control step.

        Args:
            seed: reseed the observation noise for this rollout (None: continue the runner's stream).
            perturbation: a :class:`~rpgkit.eval.perturb.Perturbation` whose masses, CoM and friction
                are written into this runner's model (for good: use a runner per perturbed trial) and
                whose pushes are applied during the rollout. Its noise level and delay are the runner's
                config (``Perturbation.sim_config``).
            recorder: optional callable ``recorder(model, data, step)`` called each control step (video).
            stop_on_fall: end the rollout at the first fall (False: keep going to the end, still flagged).
        """
        schedule = schedule or Schedule((0,))
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        for k in schedule.skills:
            if not 0 <= k < len(self.clips):
                raise RpgkitError(f"schedule names skill {k}; the runner has {len(self.clips)} clips")
        cfg = self.config
        ctrl = policy.control
        if tuple(ctrl.joint_names) != tuple(self.robot.joint_names):
            raise RpgkitError(f"policy {policy.name!r} joint order differs from the simulated {self.robot.variant}")
        substeps = round(ctrl.control_dt / cfg.sim_dt)
        if substeps < 1 or abs(substeps * cfg.sim_dt - ctrl.control_dt) > 1e-9:
            raise RpgkitError(f"control_dt {ctrl.control_dt} s is not a multiple of sim_dt {cfg.sim_dt} s")
        last = schedule.skills[-1]
        end_time = (schedule.switch_times[-1] if schedule.switch_times else 0.0) + self.clips[last].duration
        n_steps = int(np.floor(end_time / ctrl.control_dt + 1e-9)) + 1
        pushes = self._perturb(perturbation)
        self._reset(self.clips[schedule.skills[0]])
        policy.reset()
        rec: dict[str, list] = collections.defaultdict(list)
        last_action = np.zeros(len(ctrl.joint_names))
        fell, fall_time = False, None
        for step in range(n_steps):
            t = step * ctrl.control_dt
            skill, start, seg = schedule.skill_at(t)
            clip = self.clips[skill]
            inp = self._measure(last_action, skill, t - start, clip, seg)
            out = policy.act(inp)
            last_action = np.asarray(out.action, dtype=np.float64)
            ctrl = policy.control
            self._record(rec, t, skill, out, inp.reference)
            if recorder is not None:
                recorder(self.model, self.data, step)
            if step == n_steps - 1:
                break
            rec["torque"].append(self.world.step_pd(out.joint_target, ctrl.kp, ctrl.kd, substeps))
            self._push(pushes, t + ctrl.control_dt)
            if not fell and self.world.fallen():
                fell, fall_time = True, t + ctrl.control_dt
                if stop_on_fall:
                    break
        rec["torque"].append(rec["torque"][-1] if rec["torque"] else np.zeros(len(ctrl.joint_names)))
        arrays = {k: np.asarray(v) for k, v in rec.items()}
        if any(g is None for g in rec.get("gate_weights", [])):
            arrays.pop("gate_weights", None)
        arrays["torque"] = arrays["torque"][: arrays["time"].shape[0]]
        return Rollout(ctrl.control_dt, cfg.sim_dt, schedule, fell, fall_time, arrays,
                       tuple(c.name for c in self.clips))

    def _perturb(self, perturbation) -> PushSchedule:
        """Write a perturbation's model changes; its pushes (none without one)."""
        if perturbation is None:
            return PushSchedule(())
        perturbation.apply_to_model(self.model, self.robot.mj_model, self.idx)
        return PushSchedule(perturbation.pushes)

    def _push(self, pushes: PushSchedule, t: float) -> None:
        """Kick the pelvis's horizontal velocity by the pushes due at time ``t`` [s]."""
        kick = pushes.due(t)
        if kick is not None:
            self.data.qvel[:2] += kick

    def _record(self, rec: dict, t: float, skill: int, out, ref) -> None:
        d, idx = self.data, self.idx
        rec["time"].append(t)
        rec["skill"].append(skill)
        rec["joint_pos"].append(d.qpos[idx.qpos].copy())
        rec["joint_vel"].append(d.qvel[idx.qvel].copy())
        rec["root_pos"].append(d.qpos[:3].copy())
        rec["root_quat"].append(d.qpos[3:7].copy())
        rec["root_lin_vel_w"].append(d.qvel[:3].copy())
        # Free-joint angular velocity is in the body frame; store it in the world frame.
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, d.qpos[3:7])
        rec["root_ang_vel_w"].append(rot.reshape(3, 3) @ d.qvel[3:6])
        rec["body_pos_w"].append(d.site_xpos[idx.track_site].copy())
        rec["action"].append(np.asarray(out.action, dtype=np.float64))
        rec["joint_target"].append(np.asarray(out.joint_target, dtype=np.float64))
        if out.gate_weights is not None or "gate_weights" in rec:
            rec["gate_weights"].append(None if out.gate_weights is None else np.asarray(out.gate_weights))
        rec["ref_joint_pos"].append(ref.joint_pos)
        rec["ref_joint_vel"].append(ref.joint_vel)
        rec["ref_root_pos"].append(ref.root_pos)
        rec["ref_root_quat"].append(ref.root_quat)
        rec["ref_root_lin_vel_w"].append(ref.root_lin_vel_w)
        rec["ref_root_ang_vel_w"].append(ref.root_ang_vel_w)
        rec["ref_body_pos_w"].append(ref.body_pos_w)
        rec["ref_time"].append(ref.time)
