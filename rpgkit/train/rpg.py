"""RPG reference bookkeeping: episode length rule and re-anchoring a new reference under the robot.

The randomizations themselves (``transition``: Bernoulli(p_trans) -> skill ~ U(M); ``time_jump``:
Bernoulli(p_jump) -> k ~ U{1..K}) are ``rpgkit.motionlib.schedulers``; this module holds what the env
adds around them.
"""

from __future__ import annotations

from dataclasses import replace

import torch

from rpgkit.train.rotations import quat_mul, rotate_yaw, yaw_of, yaw_quat


def rpg_episode_steps(skill_lengths_s: torch.Tensor, control_dt: float) -> int:
    """Episode length T_e = sum over skills of the skill's duration (mean over its clips), in control steps."""
    return int(torch.ceil(skill_lengths_s.sum() / control_dt).item())


def skill_durations(lengths: torch.Tensor, skill_of_motion: torch.Tensor, num_skills: int) -> torch.Tensor:
    """(M,) mean clip duration [s] of each skill."""
    sums = torch.zeros(num_skills, dtype=lengths.dtype, device=lengths.device).index_add_(0, skill_of_motion, lengths)
    counts = torch.zeros(num_skills, dtype=lengths.dtype, device=lengths.device).index_add_(
        0, skill_of_motion, torch.ones_like(lengths)
    )
    return sums / counts.clamp(min=1)


def anchor_offsets(
    robot_root_pos: torch.Tensor, robot_root_quat: torch.Tensor, ref_root_pos: torch.Tensor, ref_root_quat: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Yaw (N,) and xy shift (N, 2) that put a reference's root under the robot's root (same heading).

    The reference is mapped by ``p -> Rz(yaw) p + [dx, dy, 0]``; height is kept (the clip's own).
    """
    yaw = yaw_of(robot_root_quat) - yaw_of(ref_root_quat)
    rotated = rotate_yaw(ref_root_pos, yaw)
    return yaw, robot_root_pos[:, :2] - rotated[:, :2]


def align_motion_state(s, yaw: torch.Tensor, shift_xy: torch.Tensor):
    """Apply per-env ``(yaw, shift_xy)`` to a ``MotionState`` whose fields are (N, ...) or (N, K, ...)."""
    qz = yaw_quat(yaw)
    shift = torch.cat([shift_xy, torch.zeros_like(shift_xy[:, :1])], dim=-1)

    def expand(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        while x.dim() < like.dim():
            x = x.unsqueeze(1)
        return x.expand(*like.shape[:-1], x.shape[-1])

    def pos(p):
        return rotate_yaw(p, yaw) + expand(shift, p)

    def vec(v):
        return rotate_yaw(v, yaw)

    def rot(q):
        return quat_mul(expand(qz, q), q)

    return replace(
        s,
        root_pos=pos(s.root_pos),
        root_quat=rot(s.root_quat),
        root_lin_vel=vec(s.root_lin_vel),
        root_ang_vel=vec(s.root_ang_vel),
        body_pos=pos(s.body_pos),
        body_quat=rot(s.body_quat),
        body_lin_vel=vec(s.body_lin_vel),
        body_ang_vel=vec(s.body_ang_vel),
    )
