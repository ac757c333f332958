"""Observation terms of the expert policies (paper Table "Observation Space"): actor 715, critic 836.

Every term is a small pure function over batched torch tensors. The builders stack them in a fixed,
documented order and keep the 4-step history, so code outside the training env (the sim2sim
evaluator, deploy) can build the *identical* vector from its own loop:

    from rpgkit.tracking import ActorObsBuilder, RobotState, reference_frames
    builder = ActorObsBuilder(robot, num_envs=1)              # noise off unless noise_scale > 0
    ref, future = reference_frames(lib, motion_ids, t)        # t: (1,) reference time the robot is at
    builder.reset(torch.tensor([0]), state, ref.phase)        # fills the history with the first frame
    obs = builder(state, ref, future, ref.phase)              # (1, 715); once per control step

``state`` is a :class:`RobotState`; ``ref`` is the reference frame the policy must reach at the next
control step and ``future`` the frames 1 and 2 control steps after it (``MotionState`` of
``rpgkit.motionlib``, or any object with ``joint_pos``, ``joint_vel``, ``body_pos`` fields: ``future``
with a K=2 axis after N). ``phase`` (N,) is the reference time of ``ref`` divided by the clip length.

Actor layout (sizes), in order:

====================  ====  =========================================================  =====  =====
term                  size  definition                                                 scale  noise
====================  ====  =========================================================  =====  =====
joint_pos             23    q - q_default [rad]                                        1      0.01
joint_vel             23    qdot [rad/s]                                               0.05   1.0
root_ang_vel          3     pelvis angular velocity, body frame [rad/s]                0.25   0.3
projected_gravity     3     gravity direction in the pelvis frame                      1      0.05
actions               23    last action (before scaling)                               1      0
phase                 1     reference time / clip length                               1      0
history               304   the 6 terms above at t-1, t-2, t-3, t-4 (newest first,     as     as
                            each step in the order above)                              above  above
ref_joint_pos         23    reference q - q_default                                    1      0
ref_joint_vel         23    reference qdot                                             0.05   0
ref_body_pos          81    27 reference points minus the robot's root, robot heading  1      0
                            frame (yaw only) [m]
future_joint_pos      46    reference q - q_default at +1, +2 control steps            1      0
future_body_pos       162   as ref_body_pos at +1, +2 control steps                    1      0
====================  ====  =========================================================  =====  =====

The critic sees the same terms without noise, followed by ``root_lin_vel_history`` (15: pelvis linear
velocity in the body frame x2.0 at t, t-1 .. t-4), ``body_pos_diff`` (81: reference minus robot points,
heading frame), ``base_com_offset`` (3, m) and ``link_mass_scale`` (22). Noise is uniform in
+-(noise x noise_scale) added before the scale (HumanoidVerse convention); every value is clipped to
+-100.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from rpgkit.robot import Robot
from rpgkit.tracking.rotations import quat_rotate_inverse, rotate_yaw, yaw_of

HISTORY_STEPS = 4
NUM_FUTURE = 2
CLIP = 100.0
NUM_POINTS = 27  # tracked points B: 24 bodies + both hands + head


@dataclass
class RobotState:
    """The robot's measured state, batched (N envs). Torch tensors; world frame unless noted.

    Attributes:
        root_pos (N,3) m, root_quat (N,4) wxyz, root_lin_vel (N,3) world frame m/s, root_ang_vel (N,3)
        **body** frame rad/s (the pelvis gyro; MuJoCo's free-joint ``qvel[3:6]``), joint_pos/joint_vel
        (N,J) policy order, last_actions (N,J) the policy's previous output (before scaling).
        body_pos (N,27,3), body_quat (N,27,4), body_lin_vel/body_ang_vel (N,27,3) of the tracked points:
        only rewards and the critic read them; the actor observation does not (None is fine there).
    """

    root_pos: torch.Tensor
    root_quat: torch.Tensor
    root_lin_vel: torch.Tensor
    root_ang_vel: torch.Tensor
    joint_pos: torch.Tensor
    joint_vel: torch.Tensor
    last_actions: torch.Tensor
    body_pos: torch.Tensor | None = None
    body_quat: torch.Tensor | None = None
    body_lin_vel: torch.Tensor | None = None
    body_ang_vel: torch.Tensor | None = None


@dataclass(frozen=True)
class ObsConfig:
    """Scales and noise of the proprioceptive terms (see module docstring)."""

    joint_vel_scale: float = 0.05
    ang_vel_scale: float = 0.25
    lin_vel_scale: float = 2.0
    noise_joint_pos: float = 0.01
    noise_joint_vel: float = 1.0
    noise_ang_vel: float = 0.3
    noise_gravity: float = 0.05
    noise_scale: float = 1.0  # multiplies every noise amplitude; 0 disables noise


# --- terms: pure functions ---------------------------------------------------------------------


def joint_pos_rel(q: torch.Tensor, default_q: torch.Tensor) -> torch.Tensor:
    return q - default_q


def projected_gravity(root_quat: torch.Tensor) -> torch.Tensor:
    g = torch.tensor([0.0, 0.0, -1.0], dtype=root_quat.dtype, device=root_quat.device).expand(root_quat.shape[0], 3)
    return quat_rotate_inverse(root_quat, g)


def points_in_heading_frame(points: torch.Tensor, root_pos: torch.Tensor, root_quat: torch.Tensor) -> torch.Tensor:
    """(N, B, 3) world points relative to ``root_pos``, rotated by the inverse of the root's heading."""
    return rotate_yaw(points - root_pos[:, None, :], -yaw_of(root_quat))


def vectors_in_heading_frame(vec: torch.Tensor, root_quat: torch.Tensor) -> torch.Tensor:
    return rotate_yaw(vec, -yaw_of(root_quat))


def root_lin_vel_body(root_lin_vel: torch.Tensor, root_quat: torch.Tensor) -> torch.Tensor:
    return quat_rotate_inverse(root_quat, root_lin_vel)


# --- the term tables ---------------------------------------------------------------------------
#
# One row per term: (name, size, function, scale, noise). ``size`` is a number, or a multiple of the
# joint count J or of the tracked points B ("J", "2J", "3B"); ``scale`` and ``noise`` are numbers or
# ``ObsConfig`` field names. The layouts, the noise and scale vectors and the stacked observations are
# all derived from these rows, in this order.


@dataclass(frozen=True)
class ObsTerm:
    name: str
    size: int | str  # an int, or "kJ" / "kB": k times the joint count / the number of tracked points
    fn: Callable  # proprio: fn(state, phase, default_q); reference: fn(state, ref, future, default_q)
    scale: float | str = 1.0
    noise: float | str = 0.0

    def dim(self, J: int, B: int = NUM_POINTS) -> int:
        if isinstance(self.size, int):
            return self.size
        return {"J": J, "B": B}[self.size[-1]] * int(self.size[:-1] or 1)

    def value(self, cfg: ObsConfig, which: str) -> float:
        v = getattr(self, which)
        return float(getattr(cfg, v) if isinstance(v, str) else v)


def _ref_points(state, ref, future, q0):
    return points_in_heading_frame(ref.body_pos, state.root_pos, state.root_quat).reshape(state.root_pos.shape[0], -1)


def _future_points(state, ref, future, q0):
    N = state.root_pos.shape[0]
    return points_in_heading_frame(future.body_pos.reshape(N, -1, 3), state.root_pos, state.root_quat).reshape(N, -1)


PROPRIO_TERMS = (
    ObsTerm("joint_pos", "J", lambda s, phase, q0: joint_pos_rel(s.joint_pos, q0), 1.0, "noise_joint_pos"),
    ObsTerm("joint_vel", "J", lambda s, phase, q0: s.joint_vel, "joint_vel_scale", "noise_joint_vel"),
    ObsTerm("root_ang_vel", 3, lambda s, phase, q0: s.root_ang_vel, "ang_vel_scale", "noise_ang_vel"),
    ObsTerm("projected_gravity", 3, lambda s, phase, q0: projected_gravity(s.root_quat), 1.0, "noise_gravity"),
    ObsTerm("actions", "J", lambda s, phase, q0: s.last_actions),
    ObsTerm("phase", 1, lambda s, phase, q0: phase[:, None]),
)

REFERENCE_TERMS = (
    ObsTerm("ref_joint_pos", "J", lambda s, ref, fut, q0: joint_pos_rel(ref.joint_pos, q0)),
    ObsTerm("ref_joint_vel", "J", lambda s, ref, fut, q0: ref.joint_vel, "joint_vel_scale"),
    ObsTerm("ref_body_pos", "3B", _ref_points),
    ObsTerm("future_joint_pos", f"{NUM_FUTURE}J",
            lambda s, ref, fut, q0: (fut.joint_pos - q0).reshape(s.joint_pos.shape[0], -1)),
    ObsTerm("future_body_pos", f"{NUM_FUTURE * 3}B", _future_points),
)


def proprio_layout(J: int) -> list[tuple[str, int]]:
    return [(t.name, t.dim(J)) for t in PROPRIO_TERMS]


def actor_layout(J: int, B: int = NUM_POINTS) -> list[tuple[str, int]]:
    p = proprio_layout(J)
    hist = [(f"history/t-{k}/{n}", s) for k in range(1, HISTORY_STEPS + 1) for n, s in p]
    return p + hist + [(t.name, t.dim(J, B)) for t in REFERENCE_TERMS]


def critic_layout(J: int, B: int = NUM_POINTS, num_mass_links: int = 22) -> list[tuple[str, int]]:
    return actor_layout(J, B) + [
        ("root_lin_vel_history", 3 * (HISTORY_STEPS + 1)),
        ("body_pos_diff", 3 * B),
        ("base_com_offset", 3),
        ("link_mass_scale", num_mass_links),
    ]


def _term_vector(terms, J: int, cfg: ObsConfig, which: str) -> torch.Tensor:
    return torch.cat([torch.full((t.dim(J),), t.value(cfg, which)) for t in terms])


# --- builders ----------------------------------------------------------------------------------


class ActorObsBuilder:
    """Builds the 715-value actor observation and keeps its 4-step history (see module docstring).

    Args:
        robot: the G1 (joint count and default pose).
        num_envs: N.
        cfg: scales and noise; ``ObsConfig(noise_scale=0)`` (the default here) gives clean observations.
        device: torch device; ``generator`` seeds the noise.
    """

    def __init__(
        self,
        robot: Robot,
        num_envs: int,
        cfg: ObsConfig | None = None,
        device: str = "cpu",
        generator: torch.Generator | None = None,
    ) -> None:
        self.cfg = cfg if cfg is not None else ObsConfig(noise_scale=0.0)
        self.num_envs, self.J, self.device = num_envs, robot.num_joints, device
        self.default_q = torch.as_tensor(robot.default_joint_pos, dtype=torch.float32, device=device)
        self.generator = generator
        self.proprio_dim = sum(s for _, s in proprio_layout(self.J))
        self.history = torch.zeros(num_envs, HISTORY_STEPS, self.proprio_dim, device=device)
        self._noise = _term_vector(PROPRIO_TERMS, self.J, self.cfg, "noise").to(device) * self.cfg.noise_scale
        self._scale = _term_vector(PROPRIO_TERMS, self.J, self.cfg, "scale").to(device)
        self._ref_scale = {t.name: t.value(self.cfg, "scale") for t in REFERENCE_TERMS}

    @property
    def layout(self) -> list[tuple[str, int]]:
        return actor_layout(self.J)

    @property
    def dim(self) -> int:
        return sum(s for _, s in self.layout)

    def proprio(self, state: RobotState, phase: torch.Tensor, noisy: bool = True) -> torch.Tensor:
        """(N, 76): the six proprioceptive terms, scaled (and noisy when configured)."""
        raw = torch.cat([t.fn(state, phase, self.default_q) for t in PROPRIO_TERMS], dim=-1)
        if noisy and self.cfg.noise_scale > 0:
            u = torch.rand(raw.shape, generator=self.generator, device=raw.device)
            raw = raw + (2.0 * u - 1.0) * self._noise
        return raw * self._scale

    def reference(self, state: RobotState, ref, future) -> torch.Tensor:
        """(N, 335): reference joints, points and the two future frames."""
        parts = []
        for t in REFERENCE_TERMS:
            x = t.fn(state, ref, future, self.default_q)
            scale = self._ref_scale[t.name]
            parts.append(x if scale == 1.0 else x * scale)
        return torch.cat(parts, dim=-1)

    def reset(self, ids: torch.Tensor, state: RobotState, phase: torch.Tensor) -> None:
        """Fill the history of envs ``ids`` with their current proprioception (state/phase are full-N)."""
        p = self.proprio(state, phase)[ids]
        self.history[ids] = p[:, None, :].expand(-1, HISTORY_STEPS, -1)

    def _stack(self, current: torch.Tensor, ref_part: torch.Tensor) -> torch.Tensor:
        obs = torch.cat([current, self.history.flatten(1), ref_part], dim=-1)
        self.history = torch.cat([current[:, None], self.history[:, :-1]], dim=1)
        return obs.clamp(-CLIP, CLIP)

    def __call__(
        self, state: RobotState, ref, future, phase: torch.Tensor, reference_part: torch.Tensor | None = None
    ) -> torch.Tensor:
        """(N, 715) actor observation; pushes this step into the history.

        ``reference_part`` may pass in ``self.reference(state, ref, future)`` computed already (it has
        no noise, so the actor and critic builders can share it)."""
        if reference_part is None:
            reference_part = self.reference(state, ref, future)
        return self._stack(self.proprio(state, phase), reference_part)


class CriticObsBuilder(ActorObsBuilder):
    """The 836-value critic observation: clean actor terms + privileged terms (module docstring)."""

    def __init__(
        self, robot: Robot, num_envs: int, cfg: ObsConfig | None = None, device: str = "cpu", num_mass_links: int = 22
    ) -> None:
        base = cfg if cfg is not None else ObsConfig()
        super().__init__(robot, num_envs, ObsConfig(**{**base.__dict__, "noise_scale": 0.0}), device)
        self.lin_vel_scale = base.lin_vel_scale
        self.num_mass_links = num_mass_links
        self.lin_vel_history = torch.zeros(num_envs, HISTORY_STEPS, 3, device=device)

    @property
    def layout(self) -> list[tuple[str, int]]:
        return critic_layout(self.J, num_mass_links=self.num_mass_links)

    def reset(self, ids, state, phase) -> None:
        super().reset(ids, state, phase)
        v = root_lin_vel_body(state.root_lin_vel, state.root_quat)[ids] * self.lin_vel_scale
        self.lin_vel_history[ids] = v[:, None, :].expand(-1, HISTORY_STEPS, -1)

    def __call__(
        self,
        state,
        ref,
        future,
        phase,
        com_offset: torch.Tensor = None,
        mass_scale: torch.Tensor = None,
        reference_part: torch.Tensor | None = None,
    ) -> torch.Tensor:
        N = state.joint_pos.shape[0]
        actor_part = super().__call__(state, ref, future, phase, reference_part)
        v = root_lin_vel_body(state.root_lin_vel, state.root_quat) * self.lin_vel_scale
        lin = torch.cat([v, self.lin_vel_history.flatten(1)], dim=-1)
        self.lin_vel_history = torch.cat([v[:, None], self.lin_vel_history[:, :-1]], dim=1)
        diff = vectors_in_heading_frame(ref.body_pos - state.body_pos, state.root_quat).reshape(N, -1)
        if com_offset is None:
            com_offset = torch.zeros(N, 3, device=self.device)
        if mass_scale is None:
            mass_scale = torch.ones(N, self.num_mass_links, device=self.device)
        return torch.cat([actor_part, lin, diff, com_offset, mass_scale], dim=-1).clamp(-CLIP, CLIP)
