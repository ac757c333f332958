"""The tracking env as the gate's PPO sees it (an rsl-rl ``VecEnv``): its action is the gate's 2N logits.

Every control step the frozen experts act on the 715-value observation ``S_t`` (one batched forward of all
N experts, :class:`BatchedExperts`), the logits' per-half softmax ``w_t`` blends their actions
(``rpgkit.policy.gating.mix_expert_actions``) and the tracking env steps with the blend. The reward is the
env's (the w^g column of the term table) plus the task-ID term ``w_task * exp(-||c_hat_t - c_t||^2)``
with ``c_hat_t = (w^u_t + w^l_t) / 2`` (the gate's own task estimate; the paper leaves ``c_t`` vs ``c_t^r``
undefined, this is our reading).

Observation groups (``TensorDict``): ``gate`` = ``[S_t, c_t]`` (the gate's input), ``critic`` = ``[critic
obs 836, c_t]`` (asymmetric critic), and for the smoothness loss ``gate_prev`` = the gate input one step
earlier in the same episode (the current one right after a reset) and ``prev_ok`` (0 only on the first
step after the wrapper was built). ``extras`` adds ``weights`` (N, 2, N) and ``task_reward`` (N,).
"""

from __future__ import annotations

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict
from torch import nn

from rpgkit.policy.gating import GatedPolicy, mix_expert_actions


class BatchedExperts(nn.Module):
    """All N frozen experts of a :class:`GatedPolicy` as one batched MLP: ``(B, 715) -> (B, N, J)``.

    The experts share widths and activation, so their layers stack into (N, out, in) tensors and one
    ``baddbmm`` per layer replaces N separate forwards (same numbers up to float rounding).
    """

    def __init__(self, policy: GatedPolicy) -> None:
        super().__init__()
        actors = [e.actor for e in policy.experts]
        norm = [a.obs_normalizer for a in actors]
        if isinstance(norm[0], nn.Identity):
            d = policy.obs_dim
            mean, scale = torch.zeros(len(actors), 1, d), torch.ones(len(actors), 1, d)
        else:
            mean = torch.stack([n._mean for n in norm])  # (N, 1, D)
            scale = torch.stack([n._std + n.eps for n in norm])
        self.register_buffer("mean", mean)
        self.register_buffer("scale", scale)
        mlps = [a.mlp for a in actors]
        linear = [i for i, m in enumerate(mlps[0]) if isinstance(m, nn.Linear)]
        self.weights = [torch.stack([m[i].weight.detach().t() for m in mlps]).contiguous() for i in linear]
        self.biases = [torch.stack([m[i].bias.detach()[None] for m in mlps]).contiguous() for i in linear]
        self.act = mlps[0][1]  # the activation module every hidden layer uses

    @torch.no_grad()
    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = (obs[None] - self.mean) / self.scale  # (N, B, D)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = self.act(x)
        return x.transpose(0, 1)  # (B, N, J)


class GateEnv(VecEnv):
    """``env`` (a ``TrackingEnv`` whose skills are ``policy``'s experts, in order) driven by gate logits."""

    def __init__(self, env, policy: GatedPolicy, task_reward_weight: float) -> None:
        self.env, self.policy, self.task_reward_weight = env, policy, task_reward_weight
        self.M = policy.num_experts
        self.num_envs, self.num_actions = env.num_envs, 2 * self.M
        self.max_episode_length = env.max_episode_length
        self.device, self.cfg = env.device, env.cfg
        self.experts = BatchedExperts(policy)
        self._inner = env.get_observations()
        gate = self._gate_obs(self._inner)
        self._obs = self._wrap(self._inner, gate, gate, ok=0.0)

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self.env.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.env.episode_length_buf = value

    def get_observations(self) -> TensorDict:
        return self._obs

    def task_onehot(self) -> torch.Tensor:
        """(N, M) the commanded task ``c_t`` (the env's current skill)."""
        return self.policy.task_onehot(self.env.skill)

    def _gate_obs(self, inner: TensorDict) -> torch.Tensor:
        return torch.cat([inner["policy"], self.task_onehot()], dim=-1)

    def _wrap(self, inner: TensorDict, gate: torch.Tensor, prev: torch.Tensor, ok: float) -> TensorDict:
        critic = torch.cat([inner["critic"], self.task_onehot()], dim=-1)
        return TensorDict(
            {"gate": gate, "gate_prev": prev, "prev_ok": torch.full((self.num_envs, 1), ok, device=self.device),
             "critic": critic},
            batch_size=[self.num_envs],
            device=self.device,
        )

    def blend(self, logits: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(action (N, J), weights (N, 2, M))`` of gate logits (N, 2M) for the current observation."""
        w = torch.softmax(logits.view(-1, 2, self.M), dim=-1)
        ea = self.experts(self._inner["policy"])
        return mix_expert_actions(ea, w, self.policy.upper_ids, self.policy.lower_ids), w

    def task_reward(self, w: torch.Tensor) -> torch.Tensor:
        """Per-step task-ID reward: ``dt * w_task * exp(-||c_hat - c||^2)``, ``c_hat`` = mean of both halves."""
        c_hat = 0.5 * (w[:, 0] + w[:, 1])
        return self.env.dt * self.task_reward_weight * torch.exp(-((c_hat - self.task_onehot()) ** 2).sum(-1))

    def step(self, actions: torch.Tensor):
        a, w = self.blend(actions)
        gate_now = self._obs["gate"]
        inner, rew, dones, extras = self.env.step(a)
        r_task = self.task_reward(w)  # against the task after the step, as the gate is scored
        self._inner = inner
        gate = self._gate_obs(inner)
        # the next step's predecessor, unless this world was reset (then itself: no smoothness pull)
        prev = torch.where(dones[:, None], gate, gate_now)
        self._obs = self._wrap(inner, gate, prev, ok=1.0)
        extras = {**extras, "weights": w, "task_reward": r_task}
        return self._obs, rew + r_task, dones, extras

    def close(self) -> None:
        self.env.close()
