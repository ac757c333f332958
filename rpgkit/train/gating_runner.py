"""Training the RPG gate: asymmetric PPO over frozen experts, RPG randomization on, reward w^g.

The tracking env (``rpgkit.train.env.TrackingEnv``) runs exactly as for the experts, RPG transitions
and time jumps included; its ``skill`` buffer is the commanded task ``c_t``. Every control step:

1. every expert acts on the 715-value observation (no gradients; cached for the update);
2. the gate maps ``[S_t, c_t]`` to logits (2, N); PPO's action is the logits sampled from
   ``N(logits, diag(sigma^2))`` (learned ``sigma``, 2N), the executed weights ``w_t`` are their
   per-half softmax and the robot gets the blend ``a^g`` (deterministic at deployment: softmax of the
   mean logits);
3. the env steps and returns the expert reward terms weighted with the paper's ``w^g`` column
   (:data:`GATING_REWARD_WEIGHTS`, with ``torque_diff`` ``||tau_t - tau_{t-1}||^2`` at -0.5); the runner
   adds the task-ID term ``2.0 * exp(-||c_hat_t - c_t||^2)`` with ``c_hat_t = (w^u_t + w^l_t) / 2``
   (the gate's own task estimate; the paper leaves ``c_t`` vs ``c_t^r`` undefined, this is our reading).

PPO (clipped surrogate, clipped value loss, GAE, adaptive learning rate from the KL) updates only the
gate, the logit ``sigma`` and the critic (``[critic obs 836, c_t] -> value``, asymmetric). The loss adds the
temporal smoothness regularizer ``smooth_coef * mean ||w(S_t) - w(S_{t-1})||^2`` over consecutive
steps of the same episode (``smooth_coef`` = 0.1 by default; the paper gives no value).

Run folder: ``config.yaml``, ``gating/model_<iter>.pt`` + ``gating/latest.pt`` (each a loadable
bundle: gate + experts + reference motions + training state for ``--resume``), ``metrics.csv``, ``tb/``.
"""

from __future__ import annotations

import dataclasses
import os
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import yaml
from torch import nn

from rpgkit.config_check import check_field, check_mapping, read_yaml_mapping
from rpgkit.errors import RpgkitError
from rpgkit.policy.gating import GatedPolicy, GatingNetwork, read_bundle, save_gated_bundle
from rpgkit.run_paths import resolve_stored, stored_path
from rpgkit.train.run_log import RunLog

# The paper's reward table, column w^g, in the env's term names. feet_air_time keeps the env's
# sign convention (a reward for long aerial phases, see rpgkit.train.rewards).
GATING_REWARD_WEIGHTS: dict[str, float] = {
    "joint_pos": 0.3,
    "joint_vel": 0.3,
    "body_pos": 0.6,
    "body_rot": 0.2,
    "body_vel": 0.2,
    "body_ang_vel": 0.1,
    "upper_body_pos": 0.2,
    "feet_pos": 0.6,
    "max_joint_pos": 1.0,
    "joint_pos_limits": -5.0,
    "joint_vel_limits": -3.0,
    "torque_limits": -4.0,
    "feet_contact_forces": -1e-2,
    "feet_air_time": 1.0,
    "feet_slip": -2.0,
    "torque": -1e-6,
    "torque_diff": -0.5,
    "collision": -20.0,
    "termination": -300.0,
    "alive": 0.8,
}


@dataclass(frozen=True)
class GatingConfig:
    """Gating training settings (PPO values as the experts' unless noted).

    Attributes:
        num_envs, iterations, seed, device, save_interval, torch_threads: as ``TrainConfig``.
        gate_hidden_dims: gate MLP widths; critic_hidden_dims: critic MLP widths.
        init_noise_std: initial std of the exploration noise on the gate's logits (PPO's action is the
            2N logits; the executed weights are their per-half softmax, so the robot only ever sees
            blends of expert actions, never joint-space noise).
        smooth_coef: temporal smoothness regularizer on the weights (loss coefficient).
        task_reward_weight: weight of the task-ID term (paper w^g 2.0), per second like the others.
        reward_weights: w^g of the env's terms (defaults :data:`GATING_REWARD_WEIGHTS`).
    """

    num_envs: int = 64
    iterations: int = 200
    seed: int = 0
    device: str = "cpu"
    save_interval: int = 25
    torch_threads: int = 1
    gate_hidden_dims: tuple[int, ...] = (256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    init_noise_std: float = 0.5
    smooth_coef: float = 0.1
    task_reward_weight: float = 2.0
    reward_weights: dict[str, float] = field(default_factory=lambda: dict(GATING_REWARD_WEIGHTS))
    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.0
    learning_rate: float = 3e-4
    max_grad_norm: float = 1.0
    desired_kl: float = 0.01

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @staticmethod
    def from_dict(d: dict, where: str = "gating config") -> GatingConfig:
        check_mapping(where, GatingConfig, d)
        names = {f.name for f in dataclasses.fields(GatingConfig)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise RpgkitError(f"{where}: unknown fields {unknown}; valid fields: {sorted(names)}")
        hints = typing.get_type_hints(GatingConfig)
        kw = {}
        for k, v in d.items():
            v = check_field(where, k, hints[k], v)  # type (from the hint) and range
            if k == "reward_weights":
                bad = sorted(set(v) - set(GATING_REWARD_WEIGHTS))
                if bad:
                    raise RpgkitError(
                        f"{where}.reward_weights: unknown terms {bad}; valid: {sorted(GATING_REWARD_WEIGHTS)}"
                    )
                v = {**GATING_REWARD_WEIGHTS, **v}
            kw[k] = v
        return GatingConfig(**kw)

    @staticmethod
    def from_yaml(path: str | os.PathLike) -> GatingConfig:
        path = Path(path)
        if not path.is_file():
            raise RpgkitError(f"gating config {path} not found")
        return GatingConfig.from_dict(read_yaml_mapping(path, "gating config"), str(path))


class RunningNorm:
    """Running mean / std of a stream of (B, D) batches (parallel-variance update)."""

    def __init__(self, dim: int, device) -> None:
        self.mean = torch.zeros(dim, device=device)
        self.var = torch.ones(dim, device=device)
        self.count = 1e-4

    def update(self, x: torch.Tensor) -> None:
        b = x.shape[0]
        bm, bv = x.mean(0), x.var(0, unbiased=False)
        delta, tot = bm - self.mean, self.count + b
        self.mean = self.mean + delta * b / tot
        self.var = (self.var * self.count + bv * b + delta**2 * self.count * b / tot) / tot
        self.count = tot

    @property
    def std(self) -> torch.Tensor:
        return self.var.clamp(min=1e-4).sqrt()


def _mlp(in_dim: int, out_dim: int, hidden) -> nn.Sequential:
    layers: list[nn.Module] = []
    last = in_dim
    for h in hidden:
        layers += [nn.Linear(last, h), nn.ELU()]
        last = h
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class GatingRunner:
    """PPO over the gate of ``policy`` in ``env`` (a TrackingEnv whose skills are the experts' order)."""

    def __init__(
        self,
        env,
        policy: GatedPolicy,
        cfg: GatingConfig,
        run_dir: str | os.PathLike,
        expert_checkpoints: list[dict],
        motions: list,
        log: bool = True,
    ) -> None:
        if list(env.skill_names) != list(policy.skills):
            raise RpgkitError(f"env skills {env.skill_names} and expert order {list(policy.skills)} differ")
        self.env, self.policy, self.cfg, self.run_dir, self.log = env, policy, cfg, Path(run_dir), log
        self.expert_checkpoints, self.motions = expert_checkpoints, motions
        self.device = cfg.device
        torch.manual_seed(cfg.seed)
        torch.set_num_threads(cfg.torch_threads)
        obs = env.get_observations()
        self.M, self.J = policy.num_experts, env.num_actions
        self.critic_dim = obs["critic"].shape[-1] + self.M
        self.critic = _mlp(self.critic_dim, 1, cfg.critic_hidden_dims).to(self.device)
        self.log_std = nn.Parameter(torch.full((2 * self.M,), float(np.log(cfg.init_noise_std)), device=self.device))
        self.gate_norm = RunningNorm(policy.obs_dim, self.device)
        self.critic_norm = RunningNorm(self.critic_dim, self.device)
        self.params = [*policy.gate.parameters(), self.log_std, *self.critic.parameters()]
        self.opt = torch.optim.Adam(self.params, lr=cfg.learning_rate)
        self.lr = cfg.learning_rate
        self.iteration, self.env_steps, self.wall_s = 0, 0, 0.0
        self._prev_gate_obs: torch.Tensor | None = None
        self._log = RunLog(self.run_dir, tb_prefix="gating/")
        self._ep_len = float("nan")
        # Where the experts and motions came from (stored in config.yaml for evaluation scripts).
        self.sources: dict[str, str] = {}

    # ------------------------------------------------------------------ pieces
    def gate_obs(self, obs) -> torch.Tensor:
        return torch.cat([obs["policy"], self.policy.task_onehot(self.env.skill)], dim=-1)

    def critic_obs(self, obs) -> torch.Tensor:
        return torch.cat([obs["critic"], self.policy.task_onehot(self.env.skill)], dim=-1)

    def _sync_gate_norm(self) -> None:
        g = self.policy.gate
        g.in_mean[: self.policy.obs_dim] = self.gate_norm.mean
        g.in_std[: self.policy.obs_dim] = self.gate_norm.std

    def value(self, c: torch.Tensor) -> torch.Tensor:
        return self.critic((c - self.critic_norm.mean) / self.critic_norm.std).squeeze(-1)

    def task_reward(self, w: torch.Tensor) -> torch.Tensor:
        """Per-step task-ID reward: ``dt * w_task * exp(-||c_hat - c||^2)``, ``c_hat`` = mean of both halves."""
        c_hat = 0.5 * (w[:, 0] + w[:, 1])
        c = self.policy.task_onehot(self.env.skill)
        return self.env.dt * self.cfg.task_reward_weight * torch.exp(-((c_hat - c) ** 2).sum(-1))

    # ------------------------------------------------------------------ loop
    def learn(self, iterations: int) -> None:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        cfg, env, pol = self.cfg, self.env, self.policy
        T, N, M, J = cfg.num_steps_per_env, env.num_envs, self.M, self.J
        self._open_logs()
        obs = env.get_observations()
        progress = Progress(
            TextColumn("[bold]gating iter {task.completed:.0f}/{task.total:.0f}"),
            BarColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.description}"),
            disable=not self.log,
        )
        with progress:
            bar = progress.add_task("", total=self.iteration + iterations, completed=self.iteration)
            for _ in range(iterations):
                t0 = time.perf_counter()
                gdim = pol.obs_dim + M
                buf = {
                    "gate_obs": torch.zeros(T, N, gdim),
                    "prev_obs": torch.zeros(T, N, gdim),
                    "prev_ok": torch.zeros(T, N),
                    "critic_obs": torch.zeros(T, N, self.critic_dim),
                    "expert_actions": torch.zeros(T, N, M, J),
                    "actions": torch.zeros(T, N, 2 * M),  # sampled gate logits
                    "logp": torch.zeros(T, N),
                    "mu": torch.zeros(T, N, 2 * M),
                    "values": torch.zeros(T, N),
                    "rewards": torch.zeros(T, N),
                    "dones": torch.zeros(T, N),
                    "weights": torch.zeros(T, N, 2, M),
                    "task_rew": torch.zeros(T, N),
                }
                term_sums: dict[str, float] = {}
                for t in range(T):
                    g, c = self.gate_obs(obs), self.critic_obs(obs)
                    with torch.no_grad():
                        ea = pol.expert_actions(g)
                        mu = pol.gate.logits(g).flatten(1)  # (N, 2M): explore in the gate's logit space
                        std = self.log_std.exp()
                        z = mu + std * torch.randn_like(mu)
                        logp = torch.distributions.Normal(mu, std).log_prob(z).sum(-1)
                        w = torch.softmax(z.view(-1, 2, M), dim=-1)  # the blend actually executed
                        a = _mix(ea, w, pol)
                        v = self.value(c)
                    prev = self._prev_gate_obs
                    buf["prev_obs"][t] = g if prev is None else prev
                    buf["prev_ok"][t] = 0.0 if prev is None else 1.0
                    buf["gate_obs"][t], buf["critic_obs"][t], buf["expert_actions"][t] = g, c, ea
                    buf["actions"][t], buf["logp"][t], buf["values"][t], buf["weights"][t] = z, logp, v, w
                    buf["mu"][t] = mu
                    obs, rew, dones, extras = env.step(a)
                    r_task = self.task_reward(w)
                    time_outs = extras["time_outs"].float()
                    # time-outs are not failures: bootstrap with the value (rsl-rl's rule)
                    buf["rewards"][t] = rew + r_task + cfg.gamma * v * time_outs
                    buf["task_rew"][t] = r_task
                    for k, val in extras.get("reward_terms", {}).items():  # per-step weighted share of each term
                        wk = cfg.reward_weights.get(k, 0.0)
                        term_sums[k] = term_sums.get(k, 0.0) + float(val.mean()) * wk * env.dt / T
                    buf["dones"][t] = dones.float()
                    # the next step's predecessor, unless this world was reset
                    self._prev_gate_obs = torch.where(dones[:, None], self.gate_obs(obs), g)
                    if "episode" in extras and "length" in extras["episode"]:
                        self._ep_len = float(extras["episode"]["length"])
                with torch.no_grad():
                    last_v = self.value(self.critic_obs(obs))
                returns, adv = self._gae(buf["rewards"], buf["values"], buf["dones"], last_v)
                collect_s = time.perf_counter() - t0
                losses = self._update(buf, returns, adv)
                # Normalizer statistics change only between iterations, so the log-probabilities of a
                # rollout and of its update are computed under the same input normalization.
                self.gate_norm.update(buf["gate_obs"][..., : pol.obs_dim].flatten(0, 1))
                self.critic_norm.update(buf["critic_obs"].flatten(0, 1))
                self._sync_gate_norm()
                self.iteration += 1
                self.env_steps += T * N
                it_s = time.perf_counter() - t0
                self.wall_s += it_s
                w = buf["weights"]
                row = {
                    "iteration": self.iteration,
                    "env_steps": self.env_steps,
                    "wall_s": round(self.wall_s, 2),
                    "env_steps_per_s": T * N / it_s,
                    "collect_s": collect_s,
                    "mean_reward": float(buf["rewards"].mean()),
                    "mean_task_reward": float(buf["task_rew"].mean()),
                    "mean_episode_length": self._ep_len,
                    "dones": float(buf["dones"].sum()),
                    "weight_change": float((w[1:] - w[:-1]).square().sum((-1, -2)).mean()),
                    "logit_std": float(self.log_std.detach().exp().mean()),
                    "penalty_scale": float(self.env.penalty_scale),
                    "body_dist_limit": float(self.env.body_dist_limit),
                    **{f"r/{k}": v for k, v in term_sums.items()},
                    "learning_rate": self.lr,
                    **losses,
                }
                task = buf["gate_obs"][..., pol.obs_dim :].argmax(-1)
                for m, s in enumerate(pol.skills):  # how much the commanded skill's own expert is used
                    sel = task == m
                    if sel.any():
                        row[f"{s}/w_upper_own"] = float(w[..., 0, m][sel].mean())
                        row[f"{s}/w_lower_own"] = float(w[..., 1, m][sel].mean())
                self._write_row(row)
                progress.update(
                    bar,
                    completed=self.iteration,
                    description=(
                        f"reward/step {row['mean_reward']:.3f}  task {row['mean_task_reward']:.3f}  "
                        f"dw {row['weight_change']:.4f}  {row['env_steps_per_s']:.0f} steps/s"
                    ),
                )
                if self.iteration % cfg.save_interval == 0:
                    self.save()
        self.save()
        self._log.flush()

    def _gae(self, rewards, values, dones, last_values):
        cfg = self.cfg
        adv = torch.zeros_like(rewards)
        running = torch.zeros_like(last_values)
        for t in reversed(range(rewards.shape[0])):
            next_v = last_values if t == rewards.shape[0] - 1 else values[t + 1]
            keep = 1.0 - dones[t]
            delta = rewards[t] + keep * cfg.gamma * next_v - values[t]
            running = delta + keep * cfg.gamma * cfg.lam * running
            adv[t] = running
        return adv + values, adv

    def _update(self, buf: dict, returns: torch.Tensor, adv: torch.Tensor) -> dict:
        cfg, pol = self.cfg, self.policy
        flat = {k: v.flatten(0, 1) for k, v in buf.items()}
        ret, adv = returns.flatten(), adv.flatten()
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        n = ret.shape[0]
        mb = n // cfg.num_mini_batches
        buf_std_old = self.log_std.detach().exp().clone()
        stats = {"surrogate_loss": 0.0, "value_loss": 0.0, "smooth_loss": 0.0, "kl": 0.0}
        count = 0
        for _ in range(cfg.num_learning_epochs):
            perm = torch.randperm(n)
            for i in range(cfg.num_mini_batches):
                idx = perm[i * mb : (i + 1) * mb]
                g = flat["gate_obs"][idx]
                mu = pol.gate.logits(g)
                w = torch.softmax(mu, dim=-1)
                mu = mu.flatten(1)
                std = self.log_std.exp().expand_as(mu)
                dist = torch.distributions.Normal(mu, std)
                logp = dist.log_prob(flat["actions"][idx]).sum(-1)
                ratio = torch.exp(logp - flat["logp"][idx])
                a = adv[idx]
                surrogate = -torch.min(ratio * a, ratio.clamp(1 - cfg.clip_param, 1 + cfg.clip_param) * a).mean()
                v = self.value(flat["critic_obs"][idx])
                v_old = flat["values"][idx]
                v_clip = v_old + (v - v_old).clamp(-cfg.clip_param, cfg.clip_param)
                value_loss = torch.max((v - ret[idx]) ** 2, (v_clip - ret[idx]) ** 2).mean()
                ok = flat["prev_ok"][idx]
                w_prev = pol.gate(flat["prev_obs"][idx])
                smooth = (((w - w_prev) ** 2).sum((-1, -2)) * ok).sum() / ok.sum().clamp(min=1.0)
                entropy = dist.entropy().sum(-1).mean()
                loss = (
                    surrogate + cfg.value_loss_coef * value_loss - cfg.entropy_coef * entropy + cfg.smooth_coef * smooth
                )
                self.opt.zero_grad()
                loss.backward()
                # clip actor and critic separately: the value loss must not shrink the gate's step
                nn.utils.clip_grad_norm_([*pol.gate.parameters(), self.log_std], cfg.max_grad_norm)
                nn.utils.clip_grad_norm_(list(self.critic.parameters()), cfg.max_grad_norm)
                self.opt.step()
                with torch.no_grad():  # analytic KL(old || new) of the diagonal Gaussians, as rsl-rl
                    mu_old, s_old = flat["mu"][idx], buf_std_old
                    kl = torch.log(std / s_old) + (s_old**2 + (mu_old - mu) ** 2) / (2 * std**2) - 0.5
                    kl = kl.sum(-1).mean().item()
                if kl > 2.0 * cfg.desired_kl:
                    self.lr = max(1e-5, self.lr / 1.5)
                elif 0.0 < kl < 0.5 * cfg.desired_kl:
                    self.lr = min(1e-2, self.lr * 1.5)
                for group in self.opt.param_groups:
                    group["lr"] = self.lr
                stats["surrogate_loss"] += surrogate.item()
                stats["value_loss"] += value_loss.item()
                stats["smooth_loss"] += smooth.item()
                stats["kl"] += kl
                count += 1
        return {k: v / max(count, 1) for k, v in stats.items()}

    # ------------------------------------------------------------------ logs and checkpoints
    def _open_logs(self) -> None:
        from rpgkit.policy.checkpoint import git_revision

        self._log.write_config(
            {
                "gating": self.cfg.to_dict(),
                "skills": list(self.policy.skills),
                **self.sources,
                "git_revision": git_revision(),
            }
        )

    def _write_row(self, row: dict) -> None:
        self._log.append(row, self.iteration)

    def training_state(self) -> dict:
        return {
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "wall_s": self.wall_s,
            "critic_state_dict": self.critic.state_dict(),
            "log_std": self.log_std.detach().clone(),
            "optimizer_state_dict": self.opt.state_dict(),
            "learning_rate": self.lr,
            "gate_norm": (self.gate_norm.mean, self.gate_norm.var, self.gate_norm.count),
            "critic_norm": (self.critic_norm.mean, self.critic_norm.var, self.critic_norm.count),
            # the env's curricula (termination distance, penalty scale) continue where they were
            "env_curriculum": self.env.curriculum_state(),
            "torch_rng": torch.get_rng_state(),
            "env_rng": self.env.gen.get_state(),
            "sim_rng": self.env.sim.rng.bit_generator.state,
            "config": self.cfg.to_dict(),
        }

    def save(self) -> Path:
        d = self.run_dir / "gating"
        extra = {"training_state": self.training_state(), "iteration": self.iteration}
        save_gated_bundle(d / f"model_{self.iteration}.pt", self.policy, self.expert_checkpoints, self.motions, extra)
        # policy.pt: the same bundle without the training state (critic, optimizer), small enough to commit
        slim = {"iteration": self.iteration}
        save_gated_bundle(d / "policy.pt", self.policy, self.expert_checkpoints, self.motions, slim)
        return save_gated_bundle(d / "latest.pt", self.policy, self.expert_checkpoints, self.motions, extra)

    def resume(self) -> None:
        b = read_bundle(self.run_dir / "gating" / "latest.pt")
        st = b["training_state"]
        self.policy.gate.load_state_dict(b["gate_state_dict"])
        self.critic.load_state_dict(st["critic_state_dict"])
        with torch.no_grad():
            self.log_std.copy_(st["log_std"])
        self.opt.load_state_dict(st["optimizer_state_dict"])
        self.lr = st["learning_rate"]
        self.gate_norm.mean, self.gate_norm.var, self.gate_norm.count = st["gate_norm"]
        self.critic_norm.mean, self.critic_norm.var, self.critic_norm.count = st["critic_norm"]
        self.iteration, self.env_steps, self.wall_s = st["iteration"], st["env_steps"], st["wall_s"]
        cur = st.get("env_curriculum")  # absent in bundles written before it was saved
        if cur is not None:
            self.env.load_curriculum_state(cur)
        torch.set_rng_state(st["torch_rng"])
        self.env.gen.set_state(st["env_rng"])
        self.env.sim.rng.bit_generator.state = st["sim_rng"]


def _mix(expert_actions, w, pol: GatedPolicy):
    from rpgkit.policy.gating import mix_expert_actions

    return mix_expert_actions(expert_actions, w, pol.upper_ids, pol.lower_ids)


def train_gating(
    experts_dir: str | os.PathLike,
    out: str | os.PathLike,
    cfg: GatingConfig,
    *,
    motions: str | os.PathLike | None = None,
    skills: list[str] | None = None,
    resume: bool = False,
    log: bool = True,
) -> GatingRunner:
    """Train a gate over the experts of ``experts_dir`` (an ``rpgkit train experts`` run folder).

    Args:
        motions: the reference motions (manifest/folder/file); default: the ``motions`` entry the expert
            run stored in its ``config.yaml``.
        skills: subset of the run's skills (default all), in this order.
    """
    out = Path(out)
    if resume:
        if not (out / "gating" / "latest.pt").is_file():
            raise RpgkitError(f"--resume: {out / 'gating' / 'latest.pt'} not found")
        saved = yaml.safe_load((out / "config.yaml").read_text())
        cfg = GatingConfig.from_dict({**saved["gating"], "iterations": cfg.iterations}, str(out / "config.yaml"))
        skills = skills or saved.get("skills")
    elif (out / "gating" / "latest.pt").is_file():
        raise RpgkitError(f"{out} already holds a gating run; pass --resume to continue it or choose another --out")
    torch.set_num_threads(cfg.torch_threads)
    env, policy, ckpts, chosen, motions = build_gating_env(experts_dir, cfg, motions, skills)
    runner = GatingRunner(env, policy, cfg, out, ckpts, chosen, log=log)
    runner.sources = {k: stored_path(v, out) if isinstance(v, (str, os.PathLike)) else str(v)
                      for k, v in (("experts", experts_dir), ("motions", motions))}
    if resume:
        runner.resume()
    from rpgkit.train.snapshot import saved_on_interrupt

    with saved_on_interrupt(runner, out):
        runner.learn(cfg.iterations)
    env.close()
    return runner


def build_gating_env(experts_dir: str | os.PathLike, cfg: GatingConfig, motions=None, skills: list[str] | None = None):
    """``(env, policy, expert_checkpoints, motions, motions_source)`` for gating over the experts of
    ``experts_dir``: the experts' tracking env (their TrainConfig with ``cfg``'s worlds, seed and w^g reward
    weights) over the clips of ``skills`` (default: every skill with both an expert and a motion, in the
    motions' order), a fresh :class:`GatedPolicy` (uniform gate), and where the clips came from
    (``motions``, else the expert run's stored ``motions``)."""
    from rpgkit.motionlib import MotionLib
    from rpgkit.policy.checkpoint import TRAINING_ONLY_FIELDS, ExpertPolicy, folder_checkpoint, load_expert_checkpoint
    from rpgkit.train.config import TrainConfig
    from rpgkit.train.env import TrackingEnv

    experts_dir = Path(experts_dir)
    stored = experts_dir / "config.yaml"
    if not stored.is_file():
        raise RpgkitError(f"--experts {experts_dir}: no config.yaml (is this an `rpgkit train experts` run folder?)")
    run = yaml.safe_load(stored.read_text()) or {}
    root = experts_dir / "experts"
    available = sorted(p.name for p in root.iterdir() if folder_checkpoint(p)) if root.is_dir() else []
    if not available:
        raise RpgkitError(f"--experts {experts_dir}: no experts/<skill>/latest.pt or policy.pt checkpoints")
    motions = motions or (resolve_stored(run["motions"], experts_dir) if run.get("motions") else None)
    if motions is None:
        raise RpgkitError(f"{stored} does not say which motions the experts tracked; pass --motions FILE")
    tcfg = TrainConfig.from_dict(run["config"], str(stored))
    lib_all = MotionLib.load(motions, robot=tcfg.robot, device=cfg.device)
    order = list(skills) if skills else [s for s in lib_all.skill_names if s in available]
    for s in order:
        if s not in available:
            raise RpgkitError(f"skill {s!r} has no expert in {root}; experts: {available}")
        if s not in lib_all.skill_names:
            raise RpgkitError(f"skill {s!r} has no motion in {motions}; motion skills: {lib_all.skill_names}")
    if not order:
        raise RpgkitError(f"no skill has both an expert ({available}) and a motion ({lib_all.skill_names})")
    chosen = [m for s in order for m in lib_all.motions if m.skill == s]
    lib = MotionLib(chosen, robot=tcfg.robot, device=cfg.device)
    # Keep what ExpertPolicy needs; the experts' critics and optimizer states stay in their run.
    ckpts = [
        {k: v for k, v in load_expert_checkpoint(root / s).items() if k not in TRAINING_ONLY_FIELDS} for s in order
    ]
    policy = GatedPolicy(
        [ExpertPolicy(c) for c in ckpts],
        GatingNetwork(ExpertPolicy(ckpts[0]).obs_dim + len(order), len(order), cfg.gate_hidden_dims),
    )
    tcfg = tcfg.replace(
        num_envs=cfg.num_envs,
        seed=cfg.seed,
        device=cfg.device,
        rewards=dataclasses.replace(tcfg.rewards, weights=dict(cfg.reward_weights)),
    )
    env = TrackingEnv(lib, tcfg)
    if env.obs_layout["policy"] != [tuple(x) for x in policy.obs_layout["policy"]]:
        raise RpgkitError(
            "the tracking env's actor observation layout differs from the experts'; "
            "retrain the experts with this rpgkit version"
        )
    return env, policy, ckpts, chosen, motions
