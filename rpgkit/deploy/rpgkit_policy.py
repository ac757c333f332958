"""rpgkit's own expert checkpoints behind the evaluator's policy interface.

The expert (``rpgkit.train.load_expert``) maps the paper's 715-value actor observation to 23 actions.
This adapter builds that observation with the training code's own builder
(``rpgkit.train.ActorObsBuilder`` + ``reference_frames`` over a ``MotionLib`` of the commanded clip), so
the vector is identical to training, and reads gains, default pose and action scale from the checkpoint.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rpgkit.deploy.policy import ControlSpec, PolicyInput, PolicyOutput
from rpgkit.errors import RpgkitError
from rpgkit.robot import load_robot


class RpgkitExpertPolicy:
    """An rpgkit expert checkpoint (``.pt`` file or expert folder) as a sim2sim :class:`Policy`."""

    def __init__(self, path: str | Path, control_dt: float | None = None) -> None:
        import torch

        from rpgkit.train import ActorObsBuilder, load_expert

        self.path = Path(path)
        self.expert = load_expert(self.path)
        self.name = f"{self.expert.skill}@{self.expert.iteration}"
        robot = load_robot(self.expert.robot)
        if tuple(self.expert.joint_names) != tuple(robot.joint_names):
            raise RpgkitError(f"{path}: expert joint order differs from {robot.variant}'s")
        env_cfg = (self.expert.config or {}).get("env", {})
        # The training env steps MuJoCo at 5 ms (rpgkit.robot's default) ``decimation`` times per action.
        dt = control_dt or 0.005 * int(env_cfg.get("decimation", 4))
        self.control = ControlSpec(
            joint_names=tuple(self.expert.joint_names), kp=self.expert.kp.numpy().astype(np.float64),
            kd=self.expert.kd.numpy().astype(np.float64),
            default_joint_pos=self.expert.default_joint_pos.numpy().astype(np.float64),
            action_scale=self.expert.action_scale, control_dt=dt,
        )
        self.robot = robot
        self.builder = ActorObsBuilder(robot, num_envs=1)
        self._torch = torch
        self._libs: dict[int, object] = {}
        self._fresh = True

    def reset(self) -> None:
        self._fresh = True

    def _lib(self, motion):
        from rpgkit.motionlib import MotionLib

        key = id(motion)
        if key not in self._libs:
            self._libs[key] = MotionLib([motion], robot=self.robot.variant)
        return self._libs[key]

    def act(self, inp: PolicyInput) -> PolicyOutput:
        from rpgkit.train import RobotState, reference_frames

        if inp.motion is None:
            raise RpgkitError(f"rpgkit expert {self.name!r} needs the commanded skill's reference motion")
        torch = self._torch

        def t(x: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(np.asarray(x, dtype=np.float32))[None]

        state = RobotState(
            root_pos=t(inp.root_pos), root_quat=t(inp.root_quat), root_lin_vel=t(inp.root_lin_vel_w),
            root_ang_vel=t(inp.root_ang_vel_b), joint_pos=t(inp.joint_pos), joint_vel=t(inp.joint_vel),
            last_actions=t(inp.last_action),
        )
        ids = torch.zeros(1, dtype=torch.long)
        ref, future = reference_frames(self._lib(inp.motion), ids, torch.tensor([inp.time], dtype=torch.float32),
                                       dt=self.control.control_dt)
        if self._fresh:
            self.builder.reset(ids, state, ref.phase)
            self._fresh = False
        obs = self.builder(state, ref, future, ref.phase)
        action = self.expert(obs)[0].numpy().astype(np.float64)
        action = np.clip(action, -self.control.action_clip, self.control.action_clip)
        return PolicyOutput(action, self.control.joint_target(action))
