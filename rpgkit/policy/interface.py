"""The policy interface the sim2sim runner and the deploy pipeline talk to, and the simple policies.

The runner never looks inside a policy. Each control step it hands over a :class:`PolicyInput` (the
robot's measured state, the last action, the commanded skill and that skill's reference state) and
gets back a :class:`PolicyOutput` (joint position targets, plus gate weights when a gate is inside).
Each policy builds its own observation from the input and states its own PD gains, default pose and
action scale in a :class:`ControlSpec`, read from its checkpoint or ONNX metadata.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol, runtime_checkable

import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.robot import Robot, RobotMeasurement, load_robot
from rpgkit.tracking.reference import ReferenceState


@dataclass(frozen=True)
class ControlSpec:
    """How a policy's output becomes torques. Arrays (J,) in ``joint_names`` order.

    Attributes:
        joint_names: joint order of actions and targets.
        kp: stiffness [N m/rad]; kd: damping [N m s/rad].
        default_joint_pos: target at action 0 [rad].
        action_scale: rad per unit action (target = default + scale * clip(action)).
        control_dt: policy period [s] (0.02 = 50 Hz).
        action_clip: actions are clipped to ``[-action_clip, action_clip]`` before scaling.
    """

    joint_names: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    default_joint_pos: np.ndarray
    action_scale: float = 0.25
    control_dt: float = 0.02
    action_clip: float = 100.0

    @staticmethod
    def of_robot(robot: Robot, control_dt: float = 0.02, action_clip: float = 100.0) -> ControlSpec:
        return ControlSpec(robot.joint_names, robot.kp.copy(), robot.kd.copy(), robot.default_joint_pos.copy(),
                           float(robot.action_scale), control_dt, action_clip)

    def joint_target(self, action: np.ndarray) -> np.ndarray:
        """PD target [rad] of a raw action (J,)."""
        return self.default_joint_pos + self.action_scale * np.clip(action, -self.action_clip, self.action_clip)


@dataclass(frozen=True)
class PolicyInput:
    """What a policy may see at one control step. Robot joint order; rad, rad/s, m, m/s; quat wxyz.

    Attributes:
        time: seconds since the current skill started (the reference clock).
        skill: index of the commanded skill (manifest order).
        joint_pos, joint_vel: (J,) measured joint state (with observation noise when enabled).
        root_pos: (3,) pelvis position in the world [m] (privileged in the real world).
        root_quat: (4,) pelvis orientation, wxyz.
        root_lin_vel_b: (3,) pelvis linear velocity in the pelvis frame [m/s].
        root_lin_vel_w: (3,) the same in the world frame [m/s].
        root_ang_vel_b: (3,) pelvis angular velocity in the pelvis frame (gyro) [rad/s].
        projected_gravity: (3,) unit gravity direction in the pelvis frame.
        last_action: (J,) the raw action this policy returned last step (zeros after a reset).
        reference: the commanded skill's reference at ``time`` (None for reference-free policies).
        num_skills: how many skills the evaluation knows.
        segment: index of the schedule segment (increments at every switch, also a -> a).
        motion: the commanded skill's reference motion (``RobotMotion``) for policies that query
            their own future frames; None for reference-free policies.
    """

    time: float
    skill: int
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray
    root_lin_vel_b: np.ndarray
    root_ang_vel_b: np.ndarray
    projected_gravity: np.ndarray
    last_action: np.ndarray
    reference: ReferenceState | None = None
    num_skills: int = 1
    segment: int = 0
    root_lin_vel_w: np.ndarray | None = None
    motion: object | None = None

    @classmethod
    def of(cls, meas: RobotMeasurement, *, time: float, skill: int, last_action: np.ndarray,
           reference: ReferenceState | None = None, num_skills: int = 1, segment: int = 0,
           motion: object | None = None) -> PolicyInput:
        """The policy's view of a measured robot state at reference time ``time``."""
        return cls(time=time, skill=skill, joint_pos=meas.joint_pos, joint_vel=meas.joint_vel, root_pos=meas.root_pos,
                   root_quat=meas.root_quat, root_lin_vel_b=meas.root_lin_vel_b, root_ang_vel_b=meas.root_ang_vel_b,
                   projected_gravity=meas.projected_gravity, last_action=last_action, reference=reference,
                   num_skills=num_skills, segment=segment, root_lin_vel_w=meas.root_lin_vel_w, motion=motion)


@dataclass(frozen=True)
class PolicyOutput:
    """A policy's answer: raw action (J,), joint targets (J,) [rad], optional gate weights (2N,)."""

    action: np.ndarray
    joint_target: np.ndarray
    gate_weights: np.ndarray | None = None


@runtime_checkable
class Policy(Protocol):
    """Anything the sim2sim runner can drive."""

    name: str
    control: ControlSpec

    def reset(self) -> None:
        """Forget observation history (called at the start of a rollout and when a skill starts)."""

    def act(self, inp: PolicyInput) -> PolicyOutput:
        """One control step."""


class ZeroActionPolicy:
    """Action 0 every step: the PD servos hold the default pose; there is no balance feedback."""

    def __init__(self, robot: Robot | None = None) -> None:
        robot = robot if robot is not None else load_robot("g1_23dof")
        self.name = "zero"
        self.control = ControlSpec.of_robot(robot)

    def reset(self) -> None:
        pass

    def act(self, inp: PolicyInput) -> PolicyOutput:
        a = np.zeros(len(self.control.joint_names))
        return PolicyOutput(a, self.control.joint_target(a))


class ReferenceHoldPolicy:
    """Track the reference joint angles (default pose when there is none) with the stiff ``hold`` gains."""

    def __init__(self, robot: Robot | None = None) -> None:
        variant = robot.variant if robot is not None else "g1_23dof"
        stiff = load_robot(variant, gains="hold")
        self.name = "hold"
        self.control = ControlSpec.of_robot(stiff)

    def reset(self) -> None:
        pass

    def act(self, inp: PolicyInput) -> PolicyOutput:
        c = self.control
        target = inp.reference.joint_pos if inp.reference is not None else c.default_joint_pos
        action = (target - c.default_joint_pos) / c.action_scale
        return PolicyOutput(action, c.joint_target(action))


class FrozenReferencePolicy:
    """A stand-still control for the evaluator: ``policy`` is always told it is at its clip's first frame.

    A tracking expert so driven stands in the clip's starting pose and ignores the motion; it should
    fail the evaluator's success rule without falling (``frozen:SPEC`` in ``load_policy``).
    """

    def __init__(self, policy: Policy) -> None:
        self.policy, self.name = policy, f"{policy.name} (frozen at frame 0)"

    @property
    def control(self) -> ControlSpec:
        return self.policy.control

    def reset(self) -> None:
        self.policy.reset()

    def act(self, inp: PolicyInput) -> PolicyOutput:
        ref = None if inp.reference is None else replace(inp.reference, time=0.0, phase=0.0)
        return self.policy.act(replace(inp, time=0.0, reference=ref))


@dataclass
class SwitchingPolicy:
    """The paper's baseline: one expert per skill, hard-switched on the skill command.

    The expert of the commanded skill acts alone; at every switch (a new schedule segment, also from a
    skill to itself) the new expert's observation history is reset: it starts cold, as a hard switch
    on a robot would.
    """

    experts: list
    name: str = "switch"
    _active: int = field(default=-1, init=False)
    _segment: int = field(default=-1, init=False)

    def __post_init__(self) -> None:
        if not self.experts:
            raise RpgkitError("SwitchingPolicy needs at least one expert")
        names = self.experts[0].control.joint_names
        for e in self.experts[1:]:
            if e.control.joint_names != names:
                raise RpgkitError(f"experts {self.experts[0].name!r} and {e.name!r} use different joint orders")

    @property
    def control(self) -> ControlSpec:
        return self.experts[max(self._active, 0)].control

    def reset(self) -> None:
        self._active = -1
        self._segment = -1

    def act(self, inp: PolicyInput) -> PolicyOutput:
        if len(self.experts) > 1 and inp.skill >= len(self.experts):
            raise RpgkitError(f"{self.name}: skill {inp.skill} commanded but only {len(self.experts)} experts")
        k = min(inp.skill, len(self.experts) - 1)
        if k != self._active or inp.segment != self._segment:
            self.experts[k].reset()
            self._active, self._segment = k, inp.segment
        return self.experts[k].act(inp)
