"""RPG reference bookkeeping: the episode length rule (re-anchoring lives in ``rpgkit.tracking.frames``).

The randomizations themselves (``transition``: Bernoulli(p_trans) -> skill ~ U(M); ``time_jump``:
Bernoulli(p_jump) -> k ~ U{1..K}) are ``rpgkit.motionlib.schedulers``; this module holds what the env
adds around them.
"""

from __future__ import annotations

import torch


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
