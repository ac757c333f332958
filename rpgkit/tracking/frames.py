"""Reference frames: re-anchoring a clip under the robot and the frames the policy is shown.

Shared by training (the env's RPG transitions), evaluation and deployment (``TrackingPolicy``), so a
policy sees the same reference wherever it runs.
"""

from __future__ import annotations

from dataclasses import replace

import torch

from rpgkit.tracking.rotations import quat_mul, rotate_yaw, yaw_of, yaw_quat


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


def reference_frames(
    lib,
    motion_ids: torch.Tensor,
    robot_time: torch.Tensor,
    dt: float = 0.02,
    yaw: torch.Tensor | None = None,
    shift_xy: torch.Tensor | None = None,
):
    """``(ref, future)`` exactly as the training env feeds them to the observation builders.

    Args:
        lib: a ``rpgkit.motionlib.MotionLib``.
        motion_ids: (N,) clip of each env.
        robot_time: (N,) reference time [s] the robot is at now (0 right after the clip starts).
        dt: control period [s].
        yaw, shift_xy: optional per-env re-anchoring of the clip (RPG transitions); None = as recorded.

    Returns:
        ``ref`` = the frame at ``robot_time + dt`` (the target of this control step) and ``future`` =
        frames at ``+2 dt`` and ``+3 dt`` (K axis); positions mapped by ``Rz(yaw) p + shift``. The phase
        to pass to the builder is ``ref.phase``.
    """
    target = robot_time + dt
    ref = lib.query(motion_ids, target)
    fut = lib.query_future(motion_ids, target, steps=(1, 2), dt=dt)
    if yaw is None and shift_xy is None:
        return ref, fut
    N = motion_ids.shape[0]
    yaw = yaw if yaw is not None else torch.zeros(N, device=target.device)
    shift_xy = shift_xy if shift_xy is not None else torch.zeros(N, 2, device=target.device)
    return align_motion_state(ref, yaw, shift_xy), align_motion_state(fut, yaw, shift_xy)
