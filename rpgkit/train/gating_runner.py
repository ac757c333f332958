"""Training the RPG gate with rsl-rl-lib's PPO over frozen experts, RPG randomization on, reward w^g.

The tracking env (``rpgkit.train.env.TrackingEnv``) runs exactly as for the experts, RPG transitions and
time jumps included; its ``skill`` buffer is the commanded task ``c_t``. :class:`~rpgkit.train.gate_env.GateEnv`
wraps it as an rsl-rl ``VecEnv`` whose action is the gate's 2N logits (experts and mixing inside), so
the gate is an ordinary rsl-rl actor:

1. the actor (:class:`GateModel`, the gate MLP over ``[S_t, c_t]``) gives logits (2N); PPO's action is
   the logits sampled from ``N(logits, diag(sigma^2))`` (learned ``sigma``, 2N); the executed weights
   ``w_t`` are their per-half softmax and the robot gets the blend ``a^g`` (deterministic at deployment:
   softmax of the mean logits);
2. the reward is the env's terms weighted with the paper's ``w^g`` column plus the task-ID term;
3. rsl-rl's PPO (clipped surrogate, clipped value loss, GAE with time-out bootstrapping, adaptive learning
   rate from the KL, observation normalizers) updates the gate, ``sigma`` and the critic
   (``[critic obs 836, c_t] -> value``, asymmetric). The temporal smoothness regularizer
   ``smooth_coef * mean ||w(S_t) - w(S_{t-1})||^2`` over consecutive steps of the same episode is added
   to every minibatch's loss through rsl-rl's auxiliary-loss slot (:class:`SmoothnessLoss`, :class:`GatePPO`).

With ``ppo.overlap`` the next rollout is collected by frozen copies of gate and critic while PPO updates
the live ones in a second thread (a one-iteration policy lag, as the experts' runner).

Run folder: ``config.yaml``, ``gating/model_<iter>.pt`` + ``gating/latest.pt`` (each a loadable
bundle: gate + experts + reference motions + training state for ``--resume``), ``metrics.csv``, ``tb/``.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import torch
import yaml
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.modules import EmpiricalNormalization
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict
from torch import nn

from rpgkit.errors import RpgkitError
from rpgkit.policy.gating import GatedPolicy, GatingNetwork, read_bundle, save_gated_bundle
from rpgkit.run_paths import resolve_stored, restored_path, stored_path
from rpgkit.train.config import GatingConfig
from rpgkit.train.gate_env import GateEnv
from rpgkit.train.overlap import start_distribution
from rpgkit.train.precision import keep_head_float32
from rpgkit.train.rewards import GATING_REWARD_WEIGHTS
from rpgkit.train.run_log import RunLog

__all__ = ["GATING_REWARD_WEIGHTS", "GateModel", "GatePPO", "GatingConfig", "GatingRunner", "SmoothnessLoss",
           "build_gating_env", "train_gating"]


class GateModel(MLPModel):
    """The gate as an rsl-rl actor: MLP over ``[S_t, c_t]`` -> 2N logits with a Gaussian head (log-std).

    Only the expert observation ``S_t`` is normalized (running statistics), the task one-hot passes as is;
    the last layer starts at zero (uniform weights, no expert favoured a priori). :meth:`to_gate` writes
    the weights into the bundle's :class:`~rpgkit.policy.gating.GatingNetwork`.
    """

    def __init__(self, obs: TensorDict, obs_dim: int, num_experts: int, hidden_dims, activation: str,
                 init_std: float) -> None:
        super().__init__(obs, {"actor": ["gate"]}, "actor", 2 * num_experts, hidden_dims=list(hidden_dims),
                         activation=activation, obs_normalization=False,
                         distribution_cfg={"class_name": "GaussianDistribution", "init_std": init_std,
                                           "std_type": "log"})
        self.expert_obs_dim, self.num_experts = obs_dim, num_experts
        self.obs_normalization = True
        self.obs_normalizer = EmpiricalNormalization(obs_dim)
        nn.init.zeros_(self.mlp[-1].weight)
        nn.init.zeros_(self.mlp[-1].bias)

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        return self.normalize(obs["gate"])

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        d = self.expert_obs_dim
        return torch.cat([self.obs_normalizer(x[..., :d]), x[..., d:]], dim=-1)

    def update_normalization(self, obs: TensorDict) -> None:
        self.obs_normalizer.update(obs["gate"][..., : self.expert_obs_dim])

    def weights(self, gate_obs: torch.Tensor) -> torch.Tensor:
        """(B, 2, N) softmax weights of the mean logits of raw gate inputs (B, obs_dim + N)."""
        return torch.softmax(self.mlp(self.normalize(gate_obs)).view(-1, 2, self.num_experts), dim=-1)

    @property
    def logit_std(self) -> torch.Tensor:
        return self.distribution.log_std_param.detach().exp()

    def to_gate(self, gate: GatingNetwork) -> None:
        """Copy weights and normalization into ``gate`` (same widths), the bundle's format."""
        d = self.expert_obs_dim
        with torch.no_grad():
            gate.mlp.load_state_dict(self.mlp.state_dict())
            gate.in_mean.zero_()
            gate.in_std.fill_(1.0)
            gate.in_mean[:d] = self.obs_normalizer.mean
            gate.in_std[:d] = self.obs_normalizer.std + self.obs_normalizer.eps


class SmoothnessLoss:
    """The temporal smoothness regularizer, in the slot rsl-rl's PPO gives its symmetry extension.

    rsl-rl 5.5.1's ``PPO.update`` calls ``augment_batch`` (nothing to augment here) and adds
    ``mirror_loss_coeff * compute_loss(actor, batch, n)`` to each minibatch's loss when ``use_mirror_loss``;
    its mean comes back as the ``symmetry`` loss (logged as ``smooth_loss``).
    """

    def __init__(self, coef: float) -> None:
        self.mirror_loss_coeff = coef
        self.use_mirror_loss = coef != 0.0

    def augment_batch(self, batch, original_batch_size: int) -> None:
        pass

    def compute_loss(self, actor: GateModel, batch, original_batch_size: int) -> torch.Tensor:
        """``mean ||w(S_t) - w(S_{t-1})||^2`` over the minibatch's samples that have a predecessor."""
        o = batch.observations
        w = torch.softmax(actor.output_mean.view(-1, 2, actor.num_experts), dim=-1)
        w_prev = actor.weights(o["gate_prev"])
        ok = o["prev_ok"].squeeze(-1)
        return (((w - w_prev) ** 2).sum((-1, -2)) * ok).sum() / ok.sum().clamp(min=1.0)


class GatePPO(PPO):
    """rsl-rl's PPO with the smoothness loss (:class:`SmoothnessLoss`) and, optionally, fused Adam."""

    def __init__(self, actor, critic, smooth_coef: float, fused_adam: bool, **kwargs) -> None:
        super().__init__(actor, critic, None, **kwargs)
        self.symmetry = SmoothnessLoss(smooth_coef)
        if fused_adam:  # one kernel per step instead of a loop over parameter tensors
            params = [p for g in self.optimizer.param_groups for p in g["params"]]
            self.optimizer = torch.optim.Adam(params, lr=self.learning_rate, fused=True)


class _Collector:
    """rsl-rl's own acting, transition and return code (``PPO.act``, ``process_env_step``,
    ``compute_returns``), run by the given actor and critic into the given storage: the live models, or
    frozen copies while the live ones learn (overlap)."""

    act = PPO.act
    process_env_step = PPO.process_env_step
    compute_returns = PPO.compute_returns

    def __init__(self, actor, critic, storage: RolloutStorage, gamma: float, lam: float) -> None:
        self.actor, self.critic, self.storage, self.gamma, self.lam = actor, critic, storage, gamma, lam
        self.device = storage.device
        self.transition = RolloutStorage.Transition()
        self.rnd = None
        self.normalize_advantage_per_mini_batch = False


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
        pc = cfg.ppo
        torch.manual_seed(cfg.seed)
        torch.set_num_threads(cfg.torch_threads)
        self.gate_env = GateEnv(env, policy, cfg.task_reward_weight)
        obs = self.gate_env.get_observations()
        self.M, self.J = policy.num_experts, env.num_actions
        actor = GateModel(obs, policy.obs_dim, self.M, pc.actor_hidden_dims, pc.activation, pc.init_noise_std)
        critic = MLPModel(obs, {"critic": ["critic"]}, "critic", 1, hidden_dims=list(pc.critic_hidden_dims),
                          activation=pc.activation, obs_normalization=pc.obs_normalization)
        if pc.mixed_precision:  # bf16 hidden layers, float32 gate logits and value (precision.py)
            keep_head_float32(actor), keep_head_float32(critic)
        self.alg = GatePPO(
            actor, critic, cfg.smooth_coef, pc.fused_adam,
            num_learning_epochs=pc.num_learning_epochs, num_mini_batches=pc.num_mini_batches,
            clip_param=pc.clip_param, gamma=pc.gamma, lam=pc.lam, value_loss_coef=pc.value_loss_coef,
            entropy_coef=pc.entropy_coef, learning_rate=pc.learning_rate, max_grad_norm=pc.max_grad_norm,
            schedule=pc.schedule, desired_kl=pc.desired_kl, device=self.device,
            use_mixed_precision=pc.mixed_precision,
        )
        if tuple(policy.gate.hidden_dims) != tuple(pc.actor_hidden_dims):
            raise RpgkitError(f"gate widths {policy.gate.hidden_dims} differ from ppo.actor_hidden_dims "
                              f"{tuple(pc.actor_hidden_dims)}")
        # Two storages: with overlap one fills while PPO learns from the other.
        self._storages = [RolloutStorage("rl", env.num_envs, pc.num_steps_per_env, obs, [2 * self.M], self.device)
                          for _ in range(2 if pc.overlap else 1)]
        # Frozen copies act while the live models learn (made before any forward pass: a module that has
        # run one with autograd cannot be deep-copied).
        self._frozen = (copy.deepcopy(actor), copy.deepcopy(critic)) if pc.overlap else None
        self.iteration, self.env_steps, self.wall_s = 0, 0, 0.0
        self.timings: list[dict] = []
        self._log = RunLog(self.run_dir, tb_prefix="gating/")
        self._ep_len = float("nan")
        # Where the experts and motions came from (stored in config.yaml for evaluation scripts).
        self.sources: dict[str, str] = {}
        self.sync_gate()

    # ------------------------------------------------------------------ pieces
    @property
    def actor(self) -> GateModel:
        return self.alg.actor

    def sync_gate(self) -> None:
        """Write the actor's weights into ``policy.gate`` (what the bundle stores and deployment runs)."""
        self.actor.to_gate(self.policy.gate)

    def _frozen_models(self):
        actor, critic = self._frozen
        actor.load_state_dict(self.alg.actor.state_dict())
        critic.load_state_dict(self.alg.critic.state_dict())
        actor.eval(), critic.eval()
        return actor, critic

    # ------------------------------------------------------------------ loop
    @torch.no_grad()
    def _collect(self, storage: RolloutStorage, actor, critic) -> dict:
        """One rollout of ``ppo.num_steps_per_env`` steps into ``storage`` (returns and advantages included)."""
        cfg, genv, env = self.cfg, self.gate_env, self.env
        T, N, M = cfg.ppo.num_steps_per_env, env.num_envs, self.M
        # With overlap the rollout collected during a learn() call's last update is never learnt from;
        # the next learn() call (the throughput benchmark's timed one, a caller's second call) reuses it.
        storage.clear()
        col = _Collector(actor, critic, storage, cfg.ppo.gamma, cfg.ppo.lam)
        t0 = time.perf_counter()
        obs = genv.get_observations()
        weights = torch.zeros(T, N, 2, M, device=self.device)
        task = torch.zeros(T, N, dtype=torch.long, device=self.device)
        task_rew = torch.zeros(T, N, device=self.device)
        term_sums: dict[str, float] = {}
        policy_s = 0.0
        for t in range(T):
            task[t] = env.skill
            tp = time.perf_counter()
            z = col.act(obs)
            policy_s += time.perf_counter() - tp
            obs, rew, dones, extras = genv.step(z)
            col.process_env_step(obs, rew, dones, extras)
            weights[t], task_rew[t] = extras["weights"], extras["task_reward"]
            for k, val in extras.get("reward_terms", {}).items():  # per-step weighted share of each term
                wk = cfg.rewards.weights.get(k, 0.0)
                term_sums[k] = term_sums.get(k, 0.0) + float(val.mean()) * wk * env.dt / T
            if "episode" in extras and "length" in extras["episode"]:
                self._ep_len = float(extras["episode"]["length"])
        col.compute_returns(obs)
        self.env_steps += T * N
        return {"weights": weights, "task": task, "task_rew": task_rew, "term_sums": term_sums,
                "rewards": storage.rewards.squeeze(-1).clone(), "dones": storage.dones.squeeze(-1).float().clone(),
                "collect_s": time.perf_counter() - t0, "policy_s": policy_s, "storage": storage}

    def _learn_from(self, rollout: dict) -> dict:
        t1 = time.perf_counter()
        st = self.alg.storage = rollout["storage"]
        if self.cfg.ppo.overlap:  # the adaptive rate must see this update's step, not the lag (train/overlap.py)
            for buf, p in zip(st.distribution_params, start_distribution(self.alg.actor, st.observations), strict=True):
                buf.copy_(p)  # into the storage's own buffers (the two storages alternate)
        self.alg.train_mode()
        out = self.alg.update()  # ends with the normalizer update from this rollout and clears the storage
        rollout["learn_s"] = time.perf_counter() - t1
        return {"surrogate_loss": out["surrogate"], "value_loss": out["value"], "smooth_loss": out["symmetry"],
                "entropy": out["entropy"]}

    def learn(self, iterations: int) -> None:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        cfg, pc = self.cfg, self.cfg.ppo
        self._open_logs(iterations)
        progress = Progress(
            TextColumn("[bold]gating iter {task.completed:.0f}/{task.total:.0f}"),
            BarColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.description}"),
            disable=not self.log,
        )
        pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="gate-update") if pc.overlap else None
        live = (self.alg.actor, self.alg.critic)
        with progress:
            bar = progress.add_task("", total=self.iteration + iterations, completed=self.iteration)
            rollout = None
            if pc.overlap and iterations > 0:
                rollout = self._collect(self._storages[0], *self._frozen_models())
            for _ in range(iterations):
                t0 = time.perf_counter()
                if pc.overlap:
                    frozen = self._frozen_models()
                    pending = pool.submit(self._learn_from, rollout)
                    free = self._storages[1] if rollout["storage"] is self._storages[0] else self._storages[0]
                    next_rollout = self._collect(free, *frozen)
                    losses = pending.result()
                else:
                    rollout = self._collect(self._storages[0], *live)
                    losses = self._learn_from(rollout)
                self.sync_gate()
                self.iteration += 1
                it_s = time.perf_counter() - t0
                self.wall_s += it_s
                row = self._metrics(rollout, losses, it_s)
                self._log.append(row, self.iteration)
                self.timings.append({"wall_s": it_s, "env_steps": pc.num_steps_per_env * self.env.num_envs,
                                     **self.env.pop_timing(),
                                     **{k: rollout[k] for k in ("collect_s", "learn_s", "policy_s")}})
                if pc.overlap:
                    rollout = next_rollout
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
        if pool is not None:
            pool.shutdown()
        self.save()
        self._log.flush()

    def _metrics(self, r: dict, losses: dict, it_s: float) -> dict:
        T, N = r["rewards"].shape
        w = r["weights"]
        row = {
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "wall_s": round(self.wall_s, 2),
            "env_steps_per_s": T * N / it_s,
            "collect_s": r["collect_s"],
            "learn_s": r.get("learn_s", float("nan")),
            "mean_reward": float(r["rewards"].mean()),
            "mean_task_reward": float(r["task_rew"].mean()),
            "mean_episode_length": self._ep_len,
            "dones": float(r["dones"].sum()),
            "weight_change": float((w[1:] - w[:-1]).square().sum((-1, -2)).mean()),
            "logit_std": float(self.actor.logit_std.mean()),
            "penalty_scale": float(self.env.penalty_scale),
            "body_dist_limit": float(self.env.body_dist_limit),
            **{f"r/{k}": v for k, v in r["term_sums"].items()},
            "learning_rate": self.alg.learning_rate,
            **losses,
        }
        for m, s in enumerate(self.policy.skills):  # how much the commanded skill's own expert is used
            sel = r["task"] == m
            if sel.any():
                row[f"{s}/w_upper_own"] = float(w[..., 0, m][sel].mean())
                row[f"{s}/w_lower_own"] = float(w[..., 1, m][sel].mean())
        return row

    # ------------------------------------------------------------------ logs and checkpoints
    def _open_logs(self, iterations: int) -> None:
        from rpgkit.policy.checkpoint import git_revision

        # ``iterations``: the total the run is heading for (a resume's ``--iterations`` counts from its start)
        self._log.write_config(
            {
                "gating": {**self.cfg.to_dict(), "iterations": self.iteration + iterations},
                "skills": list(self.policy.skills),
                **self.sources,
                "git_revision": git_revision(),
            }
        )

    def training_state(self) -> dict:
        return {
            "format": "rsl_rl_ppo",
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "wall_s": self.wall_s,
            **self.alg.save(),  # actor (gate + std + normalizer), critic, optimizer
            "learning_rate": self.alg.learning_rate,
            # the env's curricula (termination distance, penalty scale) continue where they were
            "env_curriculum": self.env.curriculum_state(),
            "torch_rng": torch.get_rng_state(),
            "env_rng": self.env.gen.get_state(),
            "sim_rng": self.env.sim.rng.bit_generator.state,
            "config": self.cfg.to_dict(),
        }

    def save(self) -> Path:
        self.sync_gate()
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
        if st.get("format") == "rsl_rl_ppo":
            self.alg.load(st, None, strict=True)
        else:  # written by the runner's own PPO before rsl-rl trained the gate
            self._load_own_ppo_state(b["gate_state_dict"], st)
        self.alg.learning_rate = st["learning_rate"]
        for group in self.alg.optimizer.param_groups:
            group["lr"] = self.alg.learning_rate
        self.iteration, self.env_steps, self.wall_s = st["iteration"], st["env_steps"], st["wall_s"]
        cur = st.get("env_curriculum")  # absent in bundles written before it was saved
        if cur is not None:
            self.env.load_curriculum_state(cur)
        torch.set_rng_state(st["torch_rng"])
        self.env.gen.set_state(st["env_rng"])
        self.env.sim.rng.bit_generator.state = st["sim_rng"]
        self.sync_gate()

    def _load_own_ppo_state(self, gate_state: dict, st: dict) -> None:
        """Continue a run of the former runner: gate MLP, logit std, critic and both normalizers carry over
        (their running statistics as count-weighted mean/var); Adam's moments restart."""
        actor, critic = self.alg.actor, self.alg.critic
        with torch.no_grad():
            actor.mlp.load_state_dict({k[len("mlp."):]: v for k, v in gate_state.items() if k.startswith("mlp.")})
            actor.distribution.log_std_param.copy_(st["log_std"])
            critic.mlp.load_state_dict(st["critic_state_dict"])
            for norm, (mean, var, count) in ((actor.obs_normalizer, st["gate_norm"]),
                                             (critic.obs_normalizer, st["critic_norm"])):
                norm._mean.copy_(mean[None])
                norm._var.copy_(var[None])
                norm._std.copy_(var.sqrt()[None])
                norm.count.fill_(int(count))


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
    given = motions
    env, policy, ckpts, chosen, motions = build_gating_env(experts_dir, cfg, motions, skills)
    runner = GatingRunner(env, policy, cfg, out, ckpts, chosen, log=log)
    runner.sources = {k: stored_path(v, out) if isinstance(v, (str, os.PathLike)) else str(v)
                      for k, v in (("experts", experts_dir), ("motions", motions))}
    if given is None:  # the expert run's own entry, re-stored for this folder (not the absolute path it resolved to)
        run_motions = (yaml.safe_load((Path(experts_dir) / "config.yaml").read_text()) or {})["motions"]
        runner.sources["motions"] = restored_path(run_motions, experts_dir, out)
    if resume:
        runner.resume()
    from rpgkit.train.snapshot import saved_on_interrupt

    with saved_on_interrupt(runner, out):
        runner.learn(cfg.iterations)
    env.close()
    return runner


def build_gating_env(experts_dir: str | os.PathLike, cfg: GatingConfig, motions=None, skills: list[str] | None = None):
    """``(env, policy, expert_checkpoints, motions, motions_source)`` for gating over the experts of
    ``experts_dir``: the experts' tracking env (their TrainConfig with ``cfg``'s worlds, seed and rewards,
    by default the w^g column) over the clips of ``skills`` (default: every skill with both an expert and a
    motion, in the motions' order), a fresh :class:`GatedPolicy` (uniform gate), and where the clips came from
    (``motions``, else the expert run's stored ``motions``)."""
    from rpgkit.motionlib import MotionLib
    from rpgkit.policy.checkpoint import (
        TRAINING_ONLY_FIELDS,
        ExpertPolicy,
        check_trained_clips,
        folder_checkpoint,
        load_expert_checkpoint,
    )
    from rpgkit.train.config import TrainConfig
    from rpgkit.train.env import TrackingEnv, training_library

    experts_dir = Path(experts_dir)
    stored = experts_dir / "config.yaml"
    if not stored.is_file():
        raise RpgkitError(f"--experts {experts_dir}: no config.yaml (is this an `rpgkit train experts` run folder?)")
    run = yaml.safe_load(stored.read_text()) or {}
    root = experts_dir / "experts"
    available = sorted(p.name for p in root.iterdir() if folder_checkpoint(p)) if root.is_dir() else []
    if not available:
        raise RpgkitError(f"--experts {experts_dir}: no experts/<skill>/latest.pt or policy.pt checkpoints")
    from_run = motions is None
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
    # grounded as the experts' run grounded them; the bundle stores these clips for deployment
    lib = training_library(MotionLib(chosen, robot=tcfg.robot, device=cfg.device), tcfg)
    # Keep what ExpertPolicy needs; the experts' critics and optimizer states stay in their run.
    ckpts = [
        {k: v for k, v in load_expert_checkpoint(root / s).items() if k not in TRAINING_ONLY_FIELDS} for s in order
    ]
    if from_run:  # the run's manifest may have changed since the experts trained on it
        for s, c in zip(order, ckpts, strict=True):
            check_trained_clips(c, lib.motions, str(root / s), f"{stored}'s motions ({motions})")
    experts = [ExpertPolicy(c) for c in ckpts]
    policy = GatedPolicy(
        experts, GatingNetwork(experts[0].obs_dim + len(order), len(order), cfg.ppo.actor_hidden_dims)
    )
    tcfg = tcfg.replace(
        num_envs=cfg.num_envs,
        seed=cfg.seed,
        device=cfg.device,
        rewards=cfg.rewards,
    )
    if cfg.physics_threads is not None:
        tcfg = tcfg.replace(env=dataclasses.replace(tcfg.env, num_threads=cfg.physics_threads))
    env = TrackingEnv(lib, tcfg)
    if env.obs_layout["policy"] != [tuple(x) for x in policy.obs_layout["policy"]]:
        raise RpgkitError(
            "the tracking env's actor observation layout differs from the experts'; "
            "retrain the experts with this rpgkit version"
        )
    return env, policy, ckpts, list(lib.motions), motions
