"""The locomotion slot of the control pipeline: velocity-command policies.

A locomotion policy is a :class:`rpgkit.policy.interface.Policy` (``act(PolicyInput) -> PolicyOutput``,
``control``, ``reset``) that also takes a velocity command through ``set_command(lin_vel, yaw_rate)``.
Two are provided:

- :class:`AsapDecLocoPolicy` runs ASAP's released 29-DOF decoupled locomotion policy
  (``dec_loco_g1_29dof.onnx``: 500 observations -> 12 leg actions; waist and arms are held at
  ``upper_targets`` by their PD servos). Its observation follows HumanoidVerse's decoupled-locomotion
  config as RoboJuDo's adapter reads it: terms concatenated in **alphabetical** order,
  ``actions(12) base_ang_vel(3)*0.25 command_ang_vel(1) command_base_height(1)*2 command_lin_vel(2)
  command_stand(1) cos_phase(1) dof_pos-default(29) dof_vel(29)*0.05 history(400)
  projected_gravity(3) ref_upper_dof_pos(17) sin_phase(1)``; the history holds the previous 4 frames
  of those 12 terms (100 values a frame), grouped per term and newest first. Gait phase
  ``t mod 0.8 s`` runs only in walk mode (``command_stand`` = 1); below ``stand_speed`` the policy
  is put in stand mode (``command_stand`` = 0, phase 0).
- :class:`OnnxLocomotionPolicy` runs an rpgkit-exported velocity policy (``kind = "locomotion"``),
  e.g. the stand policy rpgkit trains itself; its observation layout is read from the file.
"""

from __future__ import annotations

import collections
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.policy.interface import ControlSpec, PolicyInput, PolicyOutput
from rpgkit.policy.onnx import OnnxPolicy, read_onnx_metadata
from rpgkit.robot import Robot, load_robot


@runtime_checkable
class LocomotionPolicy(Protocol):
    name: str
    control: ControlSpec

    def reset(self) -> None: ...

    def set_command(self, lin_vel: tuple[float, float], yaw_rate: float) -> None:
        """Velocity command: forward, left [m/s] in the heading frame; yaw rate [rad/s]."""

    def act(self, inp: PolicyInput) -> PolicyOutput: ...


DEC_LOCO_OBS = 500
DEC_LOCO_ACTIONS = 12
# The 17 "upper" joints of ASAP's decoupled locomotion: waist (3) + both arms with wrists (14).
UPPER_29 = slice(12, 29)


@dataclass(frozen=True)
class DecLocoConfig:
    """Settings of the ASAP decoupled-locomotion adapter.

    Attributes:
        gait_period: gait cycle [s] (RoboJuDo's ``GAIT_PERIOD``).
        base_height: commanded pelvis height [m].
        history: frames of observation history.
        stand_speed: commands with ``|v| + |yaw rate|`` below this put the policy in stand mode.
        max_lin_vel, max_yaw_rate: the velocity command is clipped to these [m/s], [rad/s].
        upper_targets: (17,) targets of waist + arms (29-DOF order) [rad]; ``None`` = the robot's default.
    """

    gait_period: float = 0.8
    base_height: float = 0.78
    history: int = 4
    stand_speed: float = 0.05
    max_lin_vel: float = 0.8
    max_yaw_rate: float = 1.0
    upper_targets: tuple[float, ...] | None = None


# Observation terms per frame, alphabetical (HumanoidVerse concatenates sorted keys).
_DEC_LOCO_TERMS = (
    ("actions", 12), ("base_ang_vel", 3), ("command_ang_vel", 1), ("command_base_height", 1),
    ("command_lin_vel", 2), ("command_stand", 1), ("cos_phase", 1), ("dof_pos", 29), ("dof_vel", 29),
    ("projected_gravity", 3), ("ref_upper_dof_pos", 17), ("sin_phase", 1),
)  # fmt: skip


class AsapDecLocoPolicy:
    """ASAP's 29-DOF decoupled locomotion policy driving a 23- or 29-DOF G1 (see module docstring)."""

    def __init__(
        self, path: str | os.PathLike, robot: Robot | None = None, config: DecLocoConfig = DecLocoConfig()
    ) -> None:
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise RpgkitError(f"locomotion policy {self.path}: file not found")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        self.session = ort.InferenceSession(str(self.path), sess_options=opts, providers=["CPUExecutionProvider"])
        inp, out = self.session.get_inputs()[0], self.session.get_outputs()[0]
        if inp.shape[-1] != DEC_LOCO_OBS or out.shape[-1] != DEC_LOCO_ACTIONS:
            raise RpgkitError(
                f"{self.path}: expected ASAP's decoupled locomotion policy ({DEC_LOCO_OBS} observations -> "
                f"{DEC_LOCO_ACTIONS} leg actions), got {inp.shape[-1]} -> {out.shape[-1]}"
            )
        self._in, self._out = inp.name, out.name
        self.name = "asap_dec_loco"
        self.config = config
        robot = robot if robot is not None else load_robot("g1_23dof")
        # ASAP trained with its own gains and arms-down default pose: use them whatever the robot preset.
        asap = load_robot(robot.variant, gains="asap", default_pose="asap")
        self.control = ControlSpec.of_robot(asap)
        g29 = load_robot("g1_29dof", gains="asap", default_pose="asap")
        self._default29 = g29.default_joint_pos.copy()
        self._idx29 = np.array([g29.joint_names.index(n) for n in robot.joint_names])
        self._upper = (
            self._default29[UPPER_29].copy()
            if config.upper_targets is None
            else np.asarray(config.upper_targets, dtype=np.float64)
        )
        if self._upper.shape != (17,):
            raise RpgkitError(f"DecLocoConfig.upper_targets needs 17 values (waist + arms), got {self._upper.shape}")
        self.reset()

    def reset(self) -> None:
        self._last = np.zeros(DEC_LOCO_ACTIONS)
        self._hist: collections.deque = collections.deque(maxlen=self.config.history)
        zeros = [np.zeros(n) for _, n in _DEC_LOCO_TERMS]
        for _ in range(self.config.history):
            self._hist.append(zeros)
        self._phase_time = 0.0
        self._lin = np.zeros(2)
        self._yaw = 0.0

    def set_command(self, lin_vel: tuple[float, float], yaw_rate: float) -> None:
        c = self.config
        self._lin = np.clip(np.asarray(lin_vel, dtype=np.float64), -c.max_lin_vel, c.max_lin_vel)
        self._yaw = float(np.clip(yaw_rate, -c.max_yaw_rate, c.max_yaw_rate))

    def _to29(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros(29)
        out[self._idx29] = x
        return out

    def observation(self, inp: PolicyInput) -> np.ndarray:
        """The 500-value observation for ``inp`` (advances the gait clock and history)."""
        c = self.config
        walking = float(np.abs(self._lin).sum() + abs(self._yaw) > c.stand_speed)
        phase = (self._phase_time % c.gait_period) / c.gait_period if walking else 0.0
        if walking:
            self._phase_time += self.control.control_dt
        frame = [
            self._last,
            np.asarray(inp.root_ang_vel_b) * 0.25,
            np.array([self._yaw * walking]),
            np.array([c.base_height * 2.0]),
            self._lin * walking,
            np.array([walking]),
            np.array([np.cos(2 * np.pi * phase)]),
            self._to29(inp.joint_pos) - self._default29,
            self._to29(inp.joint_vel) * 0.05,
            np.asarray(inp.projected_gravity),
            self._upper,
            np.array([np.sin(2 * np.pi * phase)]),
        ]
        # history: per term, the previous frames newest first
        history = [np.concatenate([h[k] for h in reversed(self._hist)]) for k in range(len(_DEC_LOCO_TERMS))]
        obs = np.concatenate([*frame[:9], *history, *frame[9:]])
        self._hist.append(frame)
        return obs.astype(np.float32)

    def act(self, inp: PolicyInput) -> PolicyOutput:
        obs = self.observation(inp)
        a = self.session.run([self._out], {self._in: obs[None]})[0][0].astype(np.float64)
        a = np.clip(a, -100.0, 100.0)
        self._last = a.copy()
        c = self.control
        target29 = self._default29.copy()
        target29[:12] += c.action_scale * a
        target29[UPPER_29] = self._upper
        target = target29[self._idx29]
        action = (target - c.default_joint_pos) / c.action_scale
        return PolicyOutput(action, target)


class OnnxLocomotionPolicy:
    """An rpgkit-exported locomotion policy (metadata ``kind = "locomotion"``).

    Supported observation terms (names in the metadata's ``obs_terms``): ``root_ang_vel`` (3, gyro
    [rad/s]), ``projected_gravity`` (3), ``joint_pos`` (J, minus default [rad]), ``joint_vel`` (J,
    [rad/s]), ``actions`` (J, last raw action), ``command`` (3: forward, left [m/s], yaw rate [rad/s]).
    """

    TERMS = ("root_ang_vel", "projected_gravity", "joint_pos", "joint_vel", "actions", "command")

    def __init__(self, path: str | os.PathLike) -> None:
        self.net = OnnxPolicy(path)
        meta = self.net.metadata
        if meta.kind != "locomotion":
            raise RpgkitError(f"{path}: policy kind is {meta.kind!r}, expected 'locomotion'")
        unknown = [n for n, _ in meta.obs_terms if n not in self.TERMS]
        if unknown:
            raise RpgkitError(f"{path}: unsupported observation terms {unknown}; supported: {list(self.TERMS)}")
        self.name = meta.extra.get("name", Path(path).stem)
        self.control = ControlSpec(
            meta.joint_names,
            np.array(meta.kp),
            np.array(meta.kd),
            np.array(meta.default_joint_pos),
            meta.action_scale,
            meta.control_dt,
        )
        self._terms = meta.obs_terms
        self.reset()

    def reset(self) -> None:
        self._cmd = np.zeros(3)

    def set_command(self, lin_vel: tuple[float, float], yaw_rate: float) -> None:
        self._cmd = np.array([lin_vel[0], lin_vel[1], yaw_rate], dtype=np.float64)

    def act(self, inp: PolicyInput) -> PolicyOutput:
        c = self.control
        values = {
            "root_ang_vel": inp.root_ang_vel_b,
            "projected_gravity": inp.projected_gravity,
            "joint_pos": np.asarray(inp.joint_pos) - c.default_joint_pos,
            "joint_vel": inp.joint_vel,
            "actions": inp.last_action,
            "command": self._cmd,
        }
        obs = np.concatenate([np.asarray(values[n], dtype=np.float64).reshape(-1)[:size] for n, size in self._terms])
        a = self.net(obs)[0].astype(np.float64)
        return PolicyOutput(a, c.joint_target(a))


LOCOMOTION_BUILTINS = ("stand",)


def load_locomotion(spec: str, robot: Robot | None = None):
    """A locomotion policy from a spec: ``PATH.onnx`` (rpgkit export or ASAP dec_loco) or ``stand``
    (the stand policy shipped in ``rpgkit/assets/stand.pt``)."""
    if spec == "stand":
        path = Path(__file__).resolve().parents[2] / "datasets" / "policies" / "stand.onnx"
        if not path.is_file():
            raise RpgkitError(
                f"the shipped stand policy {path} is missing; train it with "
                "`python benchmarks/train_stand.py` or pass a locomotion .onnx"
            )
        return OnnxLocomotionPolicy(path)
    path = Path(spec)
    if not path.is_file():
        raise RpgkitError(
            f"locomotion policy {spec!r}: file not found; expected PATH.onnx or one of {list(LOCOMOTION_BUILTINS)}"
        )
    try:
        read_onnx_metadata(path)
    except RpgkitError:
        return AsapDecLocoPolicy(path, robot)
    return OnnxLocomotionPolicy(path)
