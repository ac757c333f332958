"""The one-iteration policy lag of ``ppo.overlap`` and rsl-rl's adaptive learning rate.

With overlap, a rollout is collected by last iteration's weights while the live weights learn from the
rollout before it. PPO's clipped ratio keeps the behaviour policy's log-probabilities (the correct
importance ratio). rsl-rl's adaptive schedule, though, compares each mini-batch's policy with the stored
distribution, so with the behaviour policy's distribution stored it measures the lag as well as the
update's own step; the lag alone is about one update's KL, which kept the rate at rsl-rl's 1e-5 floor
(docs/training.md). The schedule should see ``KL(pi_at_update_start || pi)``: :func:`start_distribution`.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict


@torch.no_grad()
def start_distribution(actor, obs: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
    """The live ``actor``'s Gaussian (mean, std), each shaped ``(*obs.batch_size, actions)``, on ``obs``."""
    was_training = actor.training
    actor.eval()
    actor(obs, stochastic_output=True)  # sets the distribution's parameters
    mean, std = actor.output_distribution_params
    actor.train(was_training)
    return mean.clone(), std.expand_as(mean).contiguous()
