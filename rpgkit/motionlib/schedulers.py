"""RPG reference schedulers (paper, "Robust Policy Gating" training): pure, seeded, batched.

``transition`` switches an environment's reference to a uniformly drawn skill ``m' ~ U(M)`` with
probability ``p_trans`` per call (the reference then restarts at that skill's first frame, which the
caller does by setting its time to 0 where ``switched``). ``time_jump`` advances the reference by
``k ~ U{1..K}`` frames with probability ``p_jump`` instead of the usual single frame.
"""

from __future__ import annotations

import torch

from rpgkit.errors import RpgkitError


def _check_probability(name: str, p: float | torch.Tensor) -> None:
    # one host read for a tensor (min and max together): on MJX/CUDA each read is a device sync, every step
    lo, hi = torch.stack(torch.aminmax(p)).tolist() if isinstance(p, torch.Tensor) and p.numel() else (p, p)
    if not 0.0 <= lo <= hi <= 1.0:
        raise RpgkitError(f"{name} must be a probability in [0, 1], got {p}")


def transition(current_skill: torch.Tensor, num_skills: int, p_trans: float | torch.Tensor,
               generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Random skill transitions.

    Args:
        current_skill: (N,) long, the skill each environment tracks now.
        num_skills: M, skills are ``0 .. M-1``.
        p_trans: probability that an environment draws a new skill this call: one for all, or (N,) one
            per environment (``rpg.switch_timing: adaptive``).
        generator: torch RNG for reproducibility (on the device of ``current_skill``).

    Returns:
        ``(switched, new_skill)``: (N,) bool, true where a new skill was drawn (uniform over all M
        skills, so it may equal the current one, as ``m' ~ U(M)`` in the paper), and (N,) long with
        the drawn skill there and ``current_skill`` elsewhere.
    """
    _check_probability("p_trans", p_trans)
    if num_skills < 1:
        raise RpgkitError(f"num_skills must be >= 1, got {num_skills}")
    dev = current_skill.device
    switched = torch.rand(current_skill.shape, generator=generator, device=dev) < p_trans
    drawn = torch.randint(num_skills, current_skill.shape, generator=generator, device=dev)
    return switched, torch.where(switched, drawn, current_skill)


def time_jump(num_envs: int, p_jump: float, K: int, generator: torch.Generator | None = None,
              device: str | torch.device = "cpu") -> torch.Tensor:
    """(num_envs,) long frames to advance: 1 normally, ``k ~ U{1..K}`` with probability ``p_jump``."""
    _check_probability("p_jump", p_jump)
    if K < 1:
        raise RpgkitError(f"K (largest jump in frames) must be >= 1, got {K}")
    jump = torch.rand(num_envs, generator=generator, device=device) < p_jump
    k = torch.randint(1, K + 1, (num_envs,), generator=generator, device=device)
    return torch.where(jump, k, torch.ones_like(k))
