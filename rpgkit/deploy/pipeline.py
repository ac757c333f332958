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

It sees the robot only through a :class:`~rpgkit.robot.RobotMeasurement` and returns PD targets with their
gains, so the same object drives MuJoCo and the real robot (the plants of :mod:`rpgkit.deploy.driver`).
"""

from __future__ import annotations

import enum
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from rpgkit.deploy.commands import ControlCommand
from rpgkit.errors import RpgkitError, UnknownNameError
from rpgkit.policy.interface import ControlSpec, Policy, PolicyInput
from rpgkit.policy.loader import load_policy
from rpgkit.robot import RobotMeasurement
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
        return PolicyInput.of(meas, time=t, skill=skill, last_action=last, reference=ref, num_skills=num_skills)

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
