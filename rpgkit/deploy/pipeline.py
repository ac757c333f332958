"""The game-like control pipeline (the paper's third contribution): locomotion <-> skills on button hold.

:class:`ControlPipeline` is a small state machine run once per control step (50 Hz):

- **locomotion** by default: the locomotion policy follows the velocity command;
- **skill** while a skill button is held: that skill's policy (its expert, or the gated policy with
  the task one-hot ``c_t`` set to the skill) tracks the skill's reference clip from its first frame;
  pressing another button switches at once (the reference restarts on the new clip);
- **stance** when the button is released or the clip ends: the locomotion policy at zero velocity,
  its targets blended in from the skill's last ones over ``stance_blend`` s, until the robot is
  steady (pelvis rate and tilt under thresholds, at least ``stance_min`` s, at most ``stance_max``),
  then back to locomotion. A skill whose clip ended replays only after its button is pressed again;
- **damping** after an e-stop (latched): zero stiffness, damping ``damping_kd``.

It sees the robot only through :class:`RobotMeasurement` and returns PD targets with their gains, so
the same object drives MuJoCo (:func:`run_sim`) and the real robot (:class:`~rpgkit.deploy.bridge.RobotBridge`).
"""

from __future__ import annotations

import enum
import os
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from rpgkit.deploy.commands import CommandSource, ControlCommand
from rpgkit.errors import RpgkitError, UnknownNameError
from rpgkit.policy.interface import ControlSpec, Policy, PolicyInput
from rpgkit.policy.loader import load_policy
from rpgkit.robot import load_robot
from rpgkit.tracking.reference import ReferenceClip, load_reference


class Mode(enum.Enum):
    LOCOMOTION = "locomotion"
    SKILL = "skill"
    STANCE = "stance"
    DAMPING = "damping"


@dataclass(frozen=True)
class SkillEntry:
    """One skill button: its name, the policy that runs it (shared by all skills for a gated
    policy), its index in that policy's task vector and its reference clip."""

    name: str
    policy: Policy
    index: int
    clip: ReferenceClip


@dataclass(frozen=True)
class SkillLibrary:
    entries: tuple[SkillEntry, ...]

    def __post_init__(self) -> None:
        names = [e.name for e in self.entries]
        if not names or len(set(names)) != len(names):
            raise RpgkitError(f"a skill library needs unique skill names, got {names}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.entries)

    def get(self, name: str) -> SkillEntry:
        for e in self.entries:
            if e.name == name:
                return e
        raise UnknownNameError("skill", name, self.names)

    @classmethod
    def from_gated(cls, policy: Policy, skills: tuple[str, ...], clips: list[ReferenceClip]) -> SkillLibrary:
        """All skills run by one (gated) policy; skill ``i`` sets task index ``i``."""
        if len(skills) != len(clips):
            raise RpgkitError(f"{len(skills)} skills but {len(clips)} reference clips")
        return cls(tuple(SkillEntry(n, policy, i, c) for i, (n, c) in enumerate(zip(skills, clips, strict=True))))

    @classmethod
    def from_manifest(cls, path: str | os.PathLike, robot=None) -> SkillLibrary:
        """Skills from a YAML manifest ``{skills: [{name, motion, policy}, ...]}``.

        ``policy`` is any spec :func:`rpgkit.policy.interface.load_policy` accepts (``asap:PATH``,
        ``PATH.onnx``, ``PATH.pt``); relative paths are resolved against the manifest's folder.
        """
        path = Path(path)
        if not path.is_file():
            raise RpgkitError(f"{path}: skill manifest not found")
        try:
            doc = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise RpgkitError(f"{path}: not valid YAML ({exc})") from None
        items = doc.get("skills") if isinstance(doc, dict) else None
        if not isinstance(items, list) or not items:
            raise RpgkitError(f"{path}: field 'skills' must be a non-empty list of {{name, motion, policy}}")
        entries = []
        for i, it in enumerate(items):
            missing = [k for k in ("name", "motion", "policy") if not isinstance(it, dict) or k not in it]
            if missing:
                raise RpgkitError(f"{path}: skills[{i}] lacks {missing}")

            def resolve(p: str) -> str:
                prefix, _, rest = p.rpartition(":") if p.startswith("asap:") else ("", "", p)
                q = Path(rest)
                q = q if q.is_absolute() else path.parent / q
                return f"{prefix}:{q}" if prefix else str(q)

            policy = load_policy(resolve(str(it["policy"])), robot)
            clip = ReferenceClip(load_reference(resolve(str(it["motion"]))), name=str(it["name"]))
            entries.append(SkillEntry(str(it["name"]), policy, 0, clip))
        return cls(tuple(entries))


@dataclass(frozen=True)
class RobotMeasurement:
    """Robot state for one control step (policy joint order; rad, rad/s, m, m/s; quaternion wxyz).
    On the real robot ``root_pos`` and ``root_lin_vel_b`` are unknown (zeros)."""

    joint_pos: np.ndarray
    joint_vel: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray
    root_lin_vel_b: np.ndarray
    root_ang_vel_b: np.ndarray
    projected_gravity: np.ndarray


@dataclass(frozen=True)
class PipelineConfig:
    """Timing and thresholds of the pipeline.

    Attributes:
        control_dt: control period [s].
        stance_blend: targets and gains blend from the skill's to the stance's over this time [s].
        stance_min, stance_max: a stance lasts at least / at most this long [s].
        steady_ang_vel: the stance ends once the pelvis turns slower than this [rad/s] ...
        steady_tilt: ... and the horizontal projected gravity is under this (0.15 ~ 9 deg).
        switch_blend: blend time when a skill starts (0 = hard switch: the RPG experts and the gate
            are trained for abrupt switches) [s].
        damping_kd: joint damping after an e-stop [N m s/rad].
        settle_error: a switch has *settled* once the mean joint error to the new reference is below
            this [rad] (reported as the switch's settle latency).
    """

    control_dt: float = 0.02
    stance_blend: float = 0.3
    stance_min: float = 0.5
    stance_max: float = 2.0
    steady_ang_vel: float = 0.6
    steady_tilt: float = 0.15
    switch_blend: float = 0.0
    damping_kd: float = 8.0
    settle_error: float = 0.15


@dataclass(frozen=True)
class PipelineStep:
    """The pipeline's output for one control step: PD target (J,) [rad] with gains (J,)."""

    mode: Mode
    skill: str | None
    joint_target: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    gate_weights: np.ndarray | None = None
    reference_joint_pos: np.ndarray | None = None


@dataclass
class SwitchEvent:
    """A command edge and how fast the pipeline answered it (all times in session seconds)."""

    time: float
    source: str  # mode/skill before
    target: str  # requested skill, or "locomotion"
    response_time: float | None = None  # first control step driven by the new policy
    settle_time: float | None = None  # skills: joints within settle_error of the reference

    @property
    def response_latency(self) -> float | None:
        return None if self.response_time is None else self.response_time - self.time

    @property
    def settle_latency(self) -> float | None:
        return None if self.settle_time is None else self.settle_time - self.time


class ControlPipeline:
    """Locomotion by default, a skill while its button is held; see the module docstring."""

    def __init__(self, skills: SkillLibrary, locomotion, config: PipelineConfig = PipelineConfig()) -> None:
        self.skills = skills
        self.locomotion = locomotion
        self.config = config
        names = tuple(locomotion.control.joint_names)
        for e in skills.entries:
            if tuple(e.policy.control.joint_names) != names:
                raise RpgkitError(f"skill {e.name!r} policy joint order differs from the locomotion policy's")
        self.joint_names = names
        self.reset()

    def reset(self, clear_events: bool = True) -> None:
        """Back to locomotion (after a fall, or a new session); ``clear_events`` drops the switch log."""
        self.mode = Mode.LOCOMOTION
        self.skill: str | None = None
        self._skill_start = 0.0
        self._stance_start = 0.0
        self._spent: str | None = None  # skill whose clip ended while its button is still held
        self._last_action: dict[int, np.ndarray] = {}
        self._prev: PipelineStep | None = None
        self._blend_from: PipelineStep | None = None
        self._blend_start = 0.0
        self._blend_time = 0.0
        if clear_events or not hasattr(self, "events"):
            self.events: list[SwitchEvent] = []
            self._last_cmd_skill: str | None = None  # kept across a fall reset: no new command edge
        self.locomotion.reset()

    # -- helpers ---------------------------------------------------------------------------------
    def _inp(self, policy, meas: RobotMeasurement, t: float, skill: int, ref, num_skills: int) -> PolicyInput:
        last = self._last_action.get(id(policy))
        if last is None:
            last = np.zeros(len(self.joint_names))
        return PolicyInput(
            time=t,
            skill=skill,
            joint_pos=meas.joint_pos,
            joint_vel=meas.joint_vel,
            root_pos=meas.root_pos,
            root_quat=meas.root_quat,
            root_lin_vel_b=meas.root_lin_vel_b,
            root_ang_vel_b=meas.root_ang_vel_b,
            projected_gravity=meas.projected_gravity,
            last_action=last,
            reference=ref,
            num_skills=num_skills,
        )

    def _start_blend(self, now: float, duration: float) -> None:
        self._blend_from = self._prev if duration > 0 else None
        self._blend_start, self._blend_time = now, duration

    def _blend(self, now: float, step: PipelineStep) -> PipelineStep:
        src = self._blend_from
        if src is None or self._blend_time <= 0:
            return step
        a = (now - self._blend_start) / self._blend_time
        if a >= 1.0:
            self._blend_from = None
            return step
        mix = lambda x, y: (1 - a) * x + a * y  # noqa: E731
        return PipelineStep(
            step.mode,
            step.skill,
            mix(src.joint_target, step.joint_target),
            mix(src.kp, step.kp),
            mix(src.kd, step.kd),
            step.gate_weights,
            step.reference_joint_pos,
        )

    def _enter_skill(self, name: str, now: float) -> None:
        entry = self.skills.get(name)
        shared = self.mode is Mode.SKILL and self.skills.get(self.skill).policy is entry.policy
        if not shared:  # a fresh policy starts with empty history; a gated policy keeps its own
            entry.policy.reset()
            self._last_action.pop(id(entry.policy), None)
        self.mode, self.skill, self._skill_start = Mode.SKILL, name, now
        self._start_blend(now, self.config.switch_blend)

    def _enter_stance(self, now: float) -> None:
        if self.mode is Mode.STANCE or self.mode is Mode.LOCOMOTION:
            return
        self.mode, self.skill, self._stance_start = Mode.STANCE, None, now
        self.locomotion.reset()
        self._last_action.pop(id(self.locomotion), None)
        self._start_blend(now, self.config.stance_blend)

    def _steady(self, meas: RobotMeasurement) -> bool:
        c = self.config
        return bool(
            np.linalg.norm(meas.root_ang_vel_b) < c.steady_ang_vel
            and np.linalg.norm(meas.projected_gravity[:2]) < c.steady_tilt
        )

    # -- the step --------------------------------------------------------------------------------
    def step(self, now: float, cmd: ControlCommand, meas: RobotMeasurement) -> PipelineStep:
        """One control step at session time ``now`` [s]."""
        c = self.config
        if cmd.estop and self.mode is not Mode.DAMPING:
            self.mode, self.skill = Mode.DAMPING, None
        if self.mode is Mode.DAMPING:
            n = len(self.joint_names)
            out = PipelineStep(
                Mode.DAMPING,
                None,
                np.asarray(meas.joint_pos, dtype=np.float64).copy(),
                np.zeros(n),
                np.full(n, c.damping_kd),
            )
            self._prev = out
            return out

        wanted = cmd.skill
        if wanted is not None and wanted not in self.skills.names:
            raise UnknownNameError("skill", wanted, self.skills.names)
        if wanted != self._last_cmd_skill:  # a command edge
            before = self.skill if self.mode is Mode.SKILL else self.mode.value
            self.events.append(SwitchEvent(now, before, wanted or "locomotion"))
            self._last_cmd_skill = wanted
            if self._spent is not None and wanted != self._spent:
                self._spent = None
        if wanted is not None and wanted != self._spent and (self.mode is not Mode.SKILL or wanted != self.skill):
            self._enter_skill(wanted, now)
        elif wanted is None and self.mode is Mode.SKILL:
            self._enter_stance(now)

        if self.mode is Mode.SKILL:
            entry = self.skills.get(self.skill)
            t_skill = now - self._skill_start
            if t_skill >= entry.clip.duration:  # the clip is over: stance, and wait for a new press
                self._spent = self.skill
                self._enter_stance(now)
        if self.mode is Mode.STANCE:
            dt = now - self._stance_start
            if dt >= c.stance_max or (dt >= c.stance_min and self._steady(meas)):
                self.mode = Mode.LOCOMOTION

        if self.mode is Mode.SKILL:
            entry = self.skills.get(self.skill)
            t_skill = now - self._skill_start
            ref = entry.clip.state(t_skill)
            out_p = entry.policy.act(self._inp(entry.policy, meas, t_skill, entry.index, ref, len(self.skills.entries)))
            self._last_action[id(entry.policy)] = np.asarray(out_p.action, dtype=np.float64)
            ctrl: ControlSpec = entry.policy.control
            out = PipelineStep(
                Mode.SKILL,
                self.skill,
                np.asarray(out_p.joint_target, dtype=np.float64),
                ctrl.kp,
                ctrl.kd,
                out_p.gate_weights,
                ref.joint_pos,
            )
        else:
            loco = self.locomotion
            if self.mode is Mode.STANCE:
                loco.set_command((0.0, 0.0), 0.0)
            else:
                loco.set_command(cmd.lin_vel, cmd.yaw_rate)
            out_p = loco.act(self._inp(loco, meas, now, 0, None, len(self.skills.entries)))
            self._last_action[id(loco)] = np.asarray(out_p.action, dtype=np.float64)
            out = PipelineStep(
                self.mode, None, np.asarray(out_p.joint_target, dtype=np.float64), loco.control.kp, loco.control.kd
            )
        out = self._blend(now, out)
        self._track_events(now, out, meas)
        self._prev = out
        return out

    def _track_events(self, now: float, out: PipelineStep, meas: RobotMeasurement) -> None:
        for ev in self.events[-3:]:
            if ev.response_time is None:
                if ev.target == "locomotion" and out.mode in (Mode.STANCE, Mode.LOCOMOTION):
                    ev.response_time = now
                elif out.mode is Mode.SKILL and out.skill == ev.target:
                    ev.response_time = now
            if ev.response_time is not None and ev.settle_time is None:
                if ev.target == "locomotion" and out.mode is Mode.LOCOMOTION:
                    ev.settle_time = now
                elif out.reference_joint_pos is not None and out.skill == ev.target:
                    err = float(np.mean(np.abs(np.asarray(meas.joint_pos) - out.reference_joint_pos)))
                    if err < self.config.settle_error:
                        ev.settle_time = now


# ------------------------------------------------------------------------------------------------
# MuJoCo session
# ------------------------------------------------------------------------------------------------


def _quat_rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    u = np.array([x, y, z])
    return v * (2.0 * w * w - 1.0) - 2.0 * w * np.cross(u, v) + 2.0 * u * np.dot(u, v)


@dataclass(frozen=True)
class SimConfig:
    """The MuJoCo side of ``rpgkit deploy sim``.

    Attributes:
        variant: simulated robot.
        sim_dt: physics step [s]; the PD loop runs at this rate (0.002 = 500 Hz, as PBHC's sim2sim).
        fall_height: a fall is the pelvis below this [m] ...
        fall_tilt: ... or the horizontal projected gravity above this (0.8 ~ 53 deg).
        reset_on_fall: put the robot back on its feet after a fall (counted) and go on.
        video_fps: frames per second of the offscreen video (rounded to a divisor of the control rate).
        width, height: video size [px].
        realtime: pace the loop to wall-clock time (viewer mode).
    """

    variant: str = "g1_23dof"
    sim_dt: float = 0.002
    fall_height: float = 0.35
    fall_tilt: float = 0.8
    reset_on_fall: bool = True
    video_fps: int = 25
    width: int = 640
    height: int = 480
    realtime: bool = False


class MujocoSession:
    """One simulated G1 with an explicit PD torque loop at ``sim_dt`` (torque actuators)."""

    def __init__(self, config: SimConfig = SimConfig()) -> None:
        import copy

        import mujoco

        self.config = config
        self.robot = load_robot(config.variant, actuator="motor", sim_dt=config.sim_dt)
        self.model = copy.deepcopy(self.robot.mj_model)
        self.data = mujoco.MjData(self.model)
        self.idx = self.robot.mj_indices(self.model)
        self._mj = mujoco

    def reset(self, joint_pos: np.ndarray | None = None) -> None:
        mj, m, d, idx = self._mj, self.model, self.data, self.idx
        mj.mj_resetData(m, d)
        d.qpos[:7] = [0.0, 0.0, self.robot.default_root_height, 1.0, 0.0, 0.0, 0.0]
        d.qpos[idx.qpos] = self.robot.default_joint_pos if joint_pos is None else joint_pos
        mj.mj_kinematics(m, d)
        geoms = idx.foot_geoms.reshape(-1)
        d.qpos[2] -= np.min(d.geom_xpos[geoms, 2] - m.geom_size[geoms, 0])  # feet on the floor
        mj.mj_forward(m, d)

    def measure(self) -> RobotMeasurement:
        d, idx = self.data, self.idx
        q = d.qpos[3:7].copy()
        return RobotMeasurement(
            d.qpos[idx.qpos].copy(),
            d.qvel[idx.qvel].copy(),
            d.qpos[:3].copy(),
            q,
            _quat_rotate_inverse(q, d.qvel[:3]),
            d.qvel[3:6].copy(),
            _quat_rotate_inverse(q, np.array([0.0, 0.0, -1.0])),
        )

    def apply(self, out: PipelineStep, duration: float) -> np.ndarray:
        """Hold ``out``'s PD target for ``duration`` s; returns the mean torque (J,) [N m]."""
        mj, m, d, idx = self._mj, self.model, self.data, self.idx
        n = max(1, round(duration / self.config.sim_dt))
        effort = self.robot.effort_limit
        tau_sum = np.zeros(len(idx.qpos))
        for _ in range(n):
            tau = out.kp * (out.joint_target - d.qpos[idx.qpos]) - out.kd * d.qvel[idx.qvel]
            tau = np.clip(tau, -effort, effort)
            d.ctrl[idx.actuator] = tau
            mj.mj_step(m, d)
            tau_sum += tau
        return tau_sum / n

    def fallen(self) -> bool:
        meas = self.measure()
        c = self.config
        return bool(meas.root_pos[2] < c.fall_height or np.linalg.norm(meas.projected_gravity[:2]) > c.fall_tilt)


@dataclass
class SessionReport:
    """What ``rpgkit deploy sim`` measured."""

    duration: float
    falls: list[float]
    events: list[SwitchEvent]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    skills: tuple[str, ...] = ()

    def summary(self) -> dict:
        def ms(x):
            return None if x is None else round(1000 * x, 1)

        return {
            "duration_s": round(self.duration, 3),
            "falls": len(self.falls),
            "fall_times_s": [round(t, 2) for t in self.falls],
            "switches": [
                {
                    "time_s": round(e.time, 3),
                    "from": e.source,
                    "to": e.target,
                    "response_ms": ms(e.response_latency),
                    "settle_ms": ms(e.settle_latency),
                }
                for e in self.events
            ],
        }


class _VideoWriter:
    def __init__(self, session: MujocoSession, path: Path, fps: int) -> None:
        import imageio

        mj = session._mj
        self.session = session
        self.renderer = mj.Renderer(session.model, session.config.height, session.config.width)
        self.cam = mj.MjvCamera()
        self.cam.type = mj.mjtCamera.mjCAMERA_TRACKING
        self.cam.trackbodyid = session.idx.body[0] if len(session.idx.body) else 1
        self.cam.distance, self.cam.elevation, self.cam.azimuth = 3.0, -15.0, 135.0
        path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
        self.path = path
        self.writer = imageio.get_writer(str(self.tmp), fps=fps, macro_block_size=1)

    def frame(self, label: str) -> None:
        import cv2

        self.renderer.update_scene(self.session.data, self.cam)
        img = np.ascontiguousarray(self.renderer.render())
        cv2.putText(img, label, (12, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
        self.writer.append_data(img)

    def close(self, ok: bool) -> None:
        self.writer.close()
        self.renderer.close()
        if ok:
            os.replace(self.tmp, self.path)
        elif self.tmp.exists():
            self.tmp.unlink()


def run_sim(
    pipeline: ControlPipeline,
    source: CommandSource,
    config: SimConfig = SimConfig(),
    *,
    duration: float | None = None,
    video: str | os.PathLike | None = None,
    viewer: bool = False,
    progress=None,
) -> SessionReport:
    """Drive ``pipeline`` in MuJoCo from ``source`` until it says quit (or ``duration`` s).

    Records per control step: time, mode, skill, joint targets/positions, root position, torques,
    gate weights. ``video`` writes an offscreen MP4 (atomically); ``viewer`` opens MuJoCo's passive
    viewer (needs a display) and paces the loop to real time.
    """
    session = MujocoSession(config)
    if tuple(session.robot.joint_names) != pipeline.joint_names:
        raise RpgkitError(f"the pipeline's joint order differs from the simulated {config.variant}")
    cdt = pipeline.config.control_dt
    frame_every = max(1, round(1.0 / (config.video_fps * cdt)))
    session.reset(pipeline.locomotion.control.default_joint_pos)
    pipeline.reset()
    writer = _VideoWriter(session, Path(video), round(1 / (frame_every * cdt))) if video else None
    handle = None
    if viewer:
        import mujoco.viewer

        handle = mujoco.viewer.launch_passive(session.model, session.data)
    rec: dict[str, list] = {
        k: []
        for k in (
            "time",
            "mode",
            "skill",
            "joint_target",
            "joint_pos",
            "root_pos",
            "torque",
            "gate_weights",
            "ref_joint_pos",
        )
    }
    falls: list[float] = []
    step, ok, fallen_now = 0, False, False
    wall0 = _time.perf_counter()
    try:
        while True:
            now = step * cdt
            cmd = source.poll(now)
            if cmd.quit or (duration is not None and now >= duration):
                break
            meas = session.measure()
            out = pipeline.step(now, cmd, meas)
            tau = session.apply(out, cdt)
            rec["time"].append(now)
            rec["mode"].append(out.mode.value)
            rec["skill"].append(out.skill or "")
            rec["joint_target"].append(out.joint_target)
            rec["joint_pos"].append(meas.joint_pos)
            rec["root_pos"].append(meas.root_pos)
            rec["torque"].append(tau)
            rec["gate_weights"].append(out.gate_weights)
            rec["ref_joint_pos"].append(out.reference_joint_pos)
            if writer is not None and step % frame_every == 0:
                label = f"{now:5.2f}s  {out.mode.value}" + (f": {out.skill}" if out.skill else "")
                writer.frame(label + ("  FALL" if fallen_now else ""))
            if session.fallen():
                if not fallen_now:
                    falls.append(now + cdt)
                fallen_now = True
                if config.reset_on_fall:
                    session.reset(pipeline.locomotion.control.default_joint_pos)
                    pipeline.reset(clear_events=False)
                    fallen_now = False
            else:
                fallen_now = False
            if handle is not None:
                if not handle.is_running():
                    break
                handle.sync()
            if config.realtime or handle is not None:
                lag = (step + 1) * cdt - (_time.perf_counter() - wall0)
                if lag > 0:
                    _time.sleep(lag)
            if progress is not None:
                progress(now)
            step += 1
        ok = True
    finally:
        if writer is not None:
            writer.close(ok)
        if handle is not None:
            handle.close()
        source.close()
    arrays: dict[str, np.ndarray] = {}
    for k, v in rec.items():
        if k in ("gate_weights", "ref_joint_pos"):  # only some steps have them: NaN elsewhere
            width = next((len(x) for x in v if x is not None), None)
            if width is not None:
                arrays[k] = np.asarray([np.full(width, np.nan) if x is None else x for x in v])
            continue
        arrays[k] = np.asarray(v)
    return SessionReport(step * cdt, falls, list(pipeline.events), arrays, pipeline.skills.names)
