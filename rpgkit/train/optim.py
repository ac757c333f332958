"""Adam with the critic on its own, fixed learning rate.

rsl-rl's PPO optimises actor and critic with one Adam and, under its adaptive schedule, sets every
parameter group's rate from the actor's KL. With the experts' action noise of 0.3 over 23 joints that KL
keeps the rate at rsl-rl's 1e-5 floor (docs/training.md), and so the critic, whose loss has nothing to do
with the policy's trust region, learns at 1e-5 too. :class:`CriticRateAdam` gives the critic's parameters
a group whose rate is restored before every step, so the schedule steers only the actor (group 0, which
rsl-rl reads back as its learning rate).
"""

from __future__ import annotations

import torch


class CriticRateAdam(torch.optim.Adam):
    """``torch.optim.Adam`` over ``actor_params`` (group 0, the schedule's rate) and ``critic_params``
    (group 1, held at ``critic_lr`` whatever the schedule writes into it)."""

    def __init__(self, actor_params, critic_params, lr: float, critic_lr: float, **kwargs) -> None:
        super().__init__([{"params": list(actor_params)},
                          {"params": list(critic_params), "lr": critic_lr, "fixed_lr": critic_lr}], lr=lr, **kwargs)

    @torch.no_grad()
    def step(self, closure=None):
        for group in self.param_groups:
            if group.get("fixed_lr") is not None:
                group["lr"] = group["fixed_lr"]
        return super().step(closure)
