"""The one-iteration policy lag of ``ppo.overlap`` and rsl-rl's adaptive learning rate.

With overlap, a rollout is collected by last iteration's weights while the live weights learn from the
rollout before it. PPO's clipped ratio keeps the behaviour policy's log-probabilities (the correct
importance ratio). rsl-rl's adaptive schedule, though, compares each mini-batch's policy with the stored
distribution, so with the behaviour policy's distribution stored it measures the lag as well as the
update's own step; the lag alone is about one update's KL, which kept the rate at rsl-rl's 1e-5 floor
(docs/training.md). The schedule should see ``KL(pi_at_update_start || pi)``: :func:`start_distribution`.

The lag also shows in the ratio itself: it starts one update's step away from 1, about a third of the
samples start outside the clip range, and the clipped surrogate's pessimistic bound then sits above 0
(measured: +0.01 to +0.05 per update with overlap, -0.02 without, docs/training.md). ``ppo.overlap_ratio:
start`` takes the ratio against the policy at the start of the update instead (:func:`start_policy`):
PPO on one-iteration-stale samples without their importance weight, the usual approximation of
asynchronous PPO.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

OVERLAP_RATIOS = ("behaviour", "start")  # ppo.overlap_ratio


@torch.no_grad()
def start_distribution(actor, obs: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
    """The live ``actor``'s Gaussian (mean, std), each shaped ``(*obs.batch_size, actions)``, on ``obs``."""
    was_training = actor.training
    actor.eval()
    actor(obs, stochastic_output=True)  # sets the distribution's parameters
    mean, std = actor.output_distribution_params
    actor.train(was_training)
    return mean.clone(), std.expand_as(mean).contiguous()


@torch.no_grad()
def start_policy(actor, obs: TensorDict, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """As :func:`start_distribution`, plus the log-probability (``obs.batch_size``) of ``actions`` under it."""
    mean, std = start_distribution(actor, obs)
    return mean, std, actor.get_output_log_prob(actions).clone()
