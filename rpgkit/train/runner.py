"""The multi-expert PPO runner of RPG (paper Algorithm 1).

All experts (one per skill) live together; in every control step each world's *active* expert (the
expert of its current skill) acts, so actions are computed per expert on the worlds it controls
(index masks, one batched forward per expert). Each transition belongs to the expert that acted; it is
used only by that expert's PPO update. When a world switches skill (an RPG transition) the acting
expert's trajectory ends there: like a time-out it is bootstrapped with that expert's value of the
state, and the new expert's trajectory starts at the next step. Returns/advantages are GAE over the
whole (T, N) rollout with these cuts; every expert's update is rsl-rl-lib's ``PPO.update`` on a
storage that holds exactly its own transitions (asymmetric actor-critic: actor 715, critic 836).

Run folder: ``config.yaml``, ``experts/<skill>/model_<iter>.pt`` + ``latest.pt``, ``tb/`` (TensorBoard),
``metrics.csv`` (one row per iteration), ``runner_state.pt`` (curriculum/sigma/RNG for ``--resume``).

Data-parallel runs (``rpgkit.train.distributed``): every rank steps its own worlds, rsl-rl's PPO averages
the updates over the ranks, an expert is updated only when every rank holds enough of its samples, and
rank 0 alone writes the run folder.
"""

from __future__ import annotations

import copy
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import torch
import yaml
from rsl_rl.algorithms import PPO
from rsl_rl.storage import RolloutStorage
from tensordict import TensorDict

from rpgkit.errors import RpgkitError
from rpgkit.policy.checkpoint import build_actor, git_revision, trained_clips
from rpgkit.run_paths import stored_path
from rpgkit.train.config import TrainConfig
from rpgkit.train.distributed import DistContext
from rpgkit.train.optim import CriticRateAdam
from rpgkit.train.overlap import OVERLAP_RATIOS, start_policy
from rpgkit.train.precision import bf16_is_fast, keep_head_float32
from rpgkit.train.rewards import TRACKING_TERMS
from rpgkit.train.run_log import RunLog
from rpgkit.train.snapshot import load_snapshot, save_snapshot, saved_on_interrupt


class MultiExpertRunner:
    """Trains one PPO expert per skill of ``env`` (a :class:`~rpgkit.train.env.TrackingEnv`).

    Args:
        env: the tracking env (its ``skill`` buffer says which expert is active in each world).
        cfg: the resolved training config (saved into ``run_dir/config.yaml``).
        run_dir: output folder.
        log: print a progress line every iteration (rich).
        dist: this process's place in a data-parallel run (default: a single process).
    """

    def __init__(
        self, env, cfg: TrainConfig, run_dir: str | os.PathLike, log: bool = True, dist: DistContext | None = None
    ) -> None:
        self.dist = dist if dist is not None else DistContext()
        self.env, self.cfg, self.run_dir, self.log = env, cfg, Path(run_dir), log and self.dist.is_main
        self.device = cfg.device
        pc = cfg.ppo
        if pc.overlap_ratio not in OVERLAP_RATIOS:
            raise RpgkitError(f"ppo.overlap_ratio: unknown ratio {pc.overlap_ratio!r}; valid: {list(OVERLAP_RATIOS)}")
        torch.manual_seed(cfg.seed)
        torch.set_num_threads(cfg.torch_threads)  # more threads than free cores slows small MLPs down
        torch.set_flush_denormal(True)
        if pc.mixed_precision and self.log and not bf16_is_fast(self.device):
            cap = torch.backends.cpu.get_cpu_capability()
            print(f"warning: ppo.mixed_precision on a CPU without AVX512-BF16 or AMX ({cap}): torch emulates "
                  "bf16 and the update runs several times slower")
        obs = env.get_observations()
        self.obs_dims = {k: obs[k].shape[-1] for k in ("policy", "critic")}
        self.skills = list(env.skill_names)
        # what each checkpoint records of its clips: fixed for the run, so hashed once, not at every save
        self._trained_clips = {k: trained_clips(env.lib.motions, k) for k in self.skills}
        self.algs: list[PPO] = []
        for _ in self.skills:
            actor, critic = build_actor(
                self.obs_dims["policy"],
                env.num_actions,
                pc.actor_hidden_dims,
                pc.activation,
                pc.init_noise_std,
                pc.obs_normalization,
                critic_dim=self.obs_dims["critic"],
            )
            if tuple(pc.critic_hidden_dims) != tuple(pc.actor_hidden_dims):
                from rsl_rl.models import MLPModel

                groups = {"actor": ["policy"], "critic": ["critic"]}
                critic = MLPModel(
                    obs[:1],
                    groups,
                    "critic",
                    1,
                    hidden_dims=list(pc.critic_hidden_dims),
                    activation=pc.activation,
                    obs_normalization=pc.obs_normalization,
                )
            if pc.mixed_precision:  # bf16 hidden layers, float32 action mean and value (precision.py)
                keep_head_float32(actor), keep_head_float32(critic)
            self.algs.append(
                PPO(
                    actor,
                    critic,
                    None,
                    num_learning_epochs=pc.num_learning_epochs,
                    num_mini_batches=pc.num_mini_batches,
                    clip_param=pc.clip_param,
                    gamma=pc.gamma,
                    lam=pc.lam,
                    value_loss_coef=pc.value_loss_coef,
                    entropy_coef=pc.entropy_coef,
                    learning_rate=pc.learning_rate,
                    max_grad_norm=pc.max_grad_norm,
                    schedule=pc.schedule,
                    desired_kl=pc.desired_kl,
                    device=self.device,
                    use_mixed_precision=pc.mixed_precision,
                    multi_gpu_cfg=self.dist.multi_gpu_cfg(),
                )
            )
            alg = self.algs[-1]
            if pc.critic_learning_rate is not None:  # the schedule steers the actor only (optim.py)
                alg.optimizer = CriticRateAdam(actor.parameters(), critic.parameters(), lr=pc.learning_rate,
                                               critic_lr=pc.critic_learning_rate, fused=pc.fused_adam or None)
            elif pc.fused_adam:  # one kernel per step instead of a loop over parameter tensors
                params = [p for g in alg.optimizer.param_groups for p in g["params"]]
                alg.optimizer = torch.optim.Adam(params, lr=pc.learning_rate, fused=True)
        self.timings: list[dict] = []
        self._frozen = None
        if pc.overlap:  # before any forward pass (see _frozen_models)
            self._frozen_models()
        self.iteration = 0
        self.env_steps = 0
        self.wall_s = 0.0
        self._log = RunLog(self.run_dir)
        self._episode_stats: dict[str, float] = {}
        # Where the reference motions came from (a manifest/folder/file path), stored in config.yaml so
        # that `train gating` and `deploy` find them without --motions.
        self.motions_source: str | None = None
        self._switches = 0  # RPG skill switches in the current iteration (logged)

    # ------------------------------------------------------------------ acting
    @torch.no_grad()
    def act(self, obs: TensorDict, skill: torch.Tensor, stochastic: bool = True, models=None):
        """Actions (N, J) of each world's active expert, plus (values, log_prob, mean, std) for storage.

        ``models``: the (actor, critic) pair of every expert that acts (default: the live ones); the
        overlapped loop passes frozen copies while the live ones are being updated.
        """
        models = models if models is not None else [(alg.actor, alg.critic) for alg in self.algs]
        N, J = obs.batch_size[0], self.env.num_actions
        actions = torch.zeros(N, J, device=self.device)
        values = torch.zeros(N, device=self.device)
        logp = torch.zeros(N, device=self.device)
        mean = torch.zeros(N, J, device=self.device)
        std = torch.ones(N, J, device=self.device)
        for m, (actor, critic) in enumerate(models):
            ids = torch.nonzero(skill == m).flatten()
            if len(ids) == 0:
                continue
            whole = len(ids) == N  # one expert owns every world (the baseline, one skill): no gather/scatter
            o = obs if whole else obs[ids]
            a = actor(o, stochastic_output=stochastic)
            v = critic(o).squeeze(-1)
            if whole:
                actions, values = a, v
            else:
                actions[ids], values[ids] = a, v
            if stochastic:
                lp = actor.get_output_log_prob(a)
                mu, sd = actor.output_distribution_params
                if whole:
                    logp, mean, std = lp, mu, sd.expand_as(mu)
                else:
                    logp[ids], mean[ids], std[ids] = lp, mu, sd
        return actions, values, logp, mean, std

    def _frozen_models(self):
        """Copies of every expert's (actor, critic) that act while the live ones learn (overlap).

        The copies are made once (a module that has run a forward pass with autograd cannot be deep-copied)
        and refreshed with the live weights and normalizer statistics each iteration."""
        if self._frozen is None:
            self._frozen = [(copy.deepcopy(alg.actor), copy.deepcopy(alg.critic)) for alg in self.algs]
        for (actor, critic), alg in zip(self._frozen, self.algs, strict=True):
            actor.load_state_dict(alg.actor.state_dict())
            critic.load_state_dict(alg.critic.state_dict())
            actor.eval(), critic.eval()
        return self._frozen

    def _collect(self, obs: TensorDict, models=None) -> tuple[dict, TensorDict]:
        """One rollout of ``ppo.num_steps_per_env`` control steps in every world."""
        pc, env = self.cfg.ppo, self.env
        T, N, J, M = pc.num_steps_per_env, env.num_envs, env.num_actions, len(self.algs)
        t0 = time.perf_counter()
        r = {
            "obs": TensorDict(
                {k: torch.zeros(T, N, d, device=self.device) for k, d in self.obs_dims.items()}, batch_size=[T, N]
            ),
            **{k: torch.zeros(T, N, device=self.device) for k in ("values", "logp", "rewards", "cut", "done")},
            "actions": torch.zeros(T, N, J, device=self.device),
            "mean": torch.zeros(T, N, J, device=self.device),
            "std": torch.zeros(T, N, J, device=self.device),
            "skill": torch.zeros(T, N, dtype=torch.long, device=self.device),
            "term_sums": torch.zeros(M, len(TRACKING_TERMS), device=self.device),
            "ep_logs": [],
            "switches": 0,
        }
        policy_s = 0.0
        for t in range(T):
            skill = env.skill.clone()
            tp = time.perf_counter()
            a, v, lp, mu, sd = self.act(obs, skill, models=models)
            policy_s += time.perf_counter() - tp
            r["obs"][t] = obs
            r["actions"][t], r["mean"][t], r["std"][t], r["skill"][t] = a, mu, sd, skill
            r["values"][t], r["logp"][t] = v, lp
            obs, rew, dones, extras = env.step(a)
            # Time-outs and skill switches end the acting expert's trajectory without a terminal
            # state: bootstrap with its value (rsl-rl's time-out rule).
            boot = extras["time_outs"] | extras["switched"]
            r["rewards"][t] = rew + pc.gamma * v * boot.float()
            r["cut"][t] = (dones | extras["switched"]).float()
            r["done"][t] = dones.float()
            terms = torch.stack([extras["reward_terms"][k] for k in TRACKING_TERMS], dim=-1)
            r["term_sums"].index_add_(0, skill, terms)
            r["switches"] += int(extras["switched"].sum())
            if "episode" in extras:
                r["ep_logs"].append({**extras["episode"], "_n": int(dones.sum())})
        r["last_values"] = self.act(obs, env.skill, stochastic=False, models=models)[1]
        r["collect_s"] = time.perf_counter() - t0
        r["policy_s"] = policy_s
        self.env_steps += T * N * self.dist.world_size  # every rank steps N worlds
        return r, obs

    def _learn_from(self, r: dict) -> list[dict]:
        """GAE and every expert's PPO update on rollout ``r``; sets ``r["learn_s"]``."""
        t1 = time.perf_counter()
        returns, adv = self._gae(r["rewards"], r["values"], r["cut"], r["last_values"])
        losses = self._update(r["obs"], r["actions"], r["values"], returns, adv, r["logp"], r["mean"], r["std"],
                              r["skill"])
        r["learn_s"] = time.perf_counter() - t1
        return losses

    # ------------------------------------------------------------------ training loop
    def learn(self, iterations: int, max_wall_s: float | None = None) -> None:
        """Run ``iterations`` PPO iterations (fewer if ``max_wall_s`` seconds of wall time pass first).

        With ``ppo.overlap`` the next rollout is collected (physics + env terms, main thread, by frozen
        copies of the experts) while the experts learn from the last one (a second thread: torch and
        MuJoCo release the GIL), so the two cores work at once. The price is a one-iteration policy
        lag, which PPO's ratio clipping absorbs (docs/training.md measures it).
        """
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        pc, env = self.cfg.ppo, self.env
        T, N, M = pc.num_steps_per_env, env.num_envs, len(self.algs)
        W = self.dist.world_size  # every rank steps N worlds
        if self.dist.enabled:  # the same networks everywhere (fresh, initialized or resumed on rank 0)
            for alg in self.algs:
                alg.broadcast_parameters()
        if self.dist.is_main:
            self._open_logs(iterations)
        obs = env.get_observations()
        start_it = self.iteration
        progress = Progress(
            TextColumn("[bold]iter {task.completed:.0f}/{task.total:.0f}"),
            BarColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.description}"),
            disable=not self.log,
            transient=False,
        )
        pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ppo-update") if pc.overlap else None
        with progress:
            task = progress.add_task("", total=start_it + iterations, completed=start_it)
            learn_t0 = time.perf_counter()
            rollout = None
            if pc.overlap and iterations > 0:
                rollout, obs = self._collect(obs)
            for _ in range(iterations):
                t0 = time.perf_counter()
                if pc.overlap:
                    frozen = self._frozen_models()
                    pending = pool.submit(self._learn_from, rollout)
                    next_rollout, obs = self._collect(obs, models=frozen)
                    losses = pending.result()
                else:
                    rollout, obs = self._collect(obs)
                    losses = self._learn_from(rollout)
                self.iteration += 1
                it_s = time.perf_counter() - t0
                self.wall_s += it_s
                self._switches = rollout["switches"]
                counts = torch.bincount(rollout["skill"].flatten(), minlength=M).float()
                row = self._metrics(
                    rollout["rewards"], rollout["skill"], counts, rollout["term_sums"], rollout["ep_logs"], losses,
                    T * N * W / it_s, rollout["collect_s"], rollout["learn_s"],
                )
                self._write_row(row)
                # Where this iteration's time went (benchmarks/train_throughput.py reads it).
                self.timings.append({"wall_s": it_s, "env_steps": T * N * W, **env.pop_timing(),
                                     **{k: rollout[k] for k in ("collect_s", "learn_s", "policy_s")}})
                if pc.overlap:
                    rollout = next_rollout
                progress.update(
                    task,
                    completed=self.iteration,
                    description=(
                        f"reward/step {row['mean_reward']:.3f}  ep_len {row['mean_episode_length']:.1f}  "
                        f"track {row['mean_tracking']:.3f}  {row['env_steps_per_s']:.0f} steps/s"
                    ),
                )
                if self.iteration % self.cfg.save_interval == 0:
                    self.save()
                if max_wall_s is not None and self._out_of_time(time.perf_counter() - learn_t0 > max_wall_s):
                    break
        if pool is not None:
            pool.shutdown()
        self.save()
        if self.dist.is_main:
            self._log.flush()

    def _out_of_time(self, mine: bool) -> bool:
        """Stop when any rank's wall-time budget is spent (all ranks must run the same iterations)."""
        return bool(self.dist.sum(torch.tensor([int(mine)], device=self.device)).item())

    def _gae(self, rewards, values, cut, last_values):
        pc = self.cfg.ppo
        T = rewards.shape[0]
        adv = torch.zeros_like(rewards)
        running = torch.zeros_like(last_values)
        for t in reversed(range(T)):
            next_v = last_values if t == T - 1 else values[t + 1]
            keep = 1.0 - cut[t]
            delta = rewards[t] + keep * pc.gamma * next_v - values[t]
            running = delta + keep * pc.gamma * pc.lam * running
            adv[t] = running
        return adv + values, adv

    def _update(self, obs, actions, values, returns, adv, logp, mean, std, skill) -> list[dict]:
        losses = []
        flat_skill = skill.flatten()
        fo = obs.flatten(0, 1)
        # PPO.update is collective over the ranks: an expert is updated everywhere or nowhere.
        fewest = self.dist.min(torch.bincount(flat_skill, minlength=len(self.algs)))
        for m, alg in enumerate(self.algs):
            ids = torch.nonzero(flat_skill == m).flatten()
            if int(fewest[m]) < 2 * alg.num_mini_batches:
                losses.append({})
                continue
            n = len(ids)
            o = fo[ids]
            st = RolloutStorage("rl", n, 1, o, [self.env.num_actions], self.device)
            st.observations[0] = o
            st.actions[0] = actions.flatten(0, 1)[ids]
            st.values[0] = values.flatten()[ids, None]
            st.returns[0] = returns.flatten()[ids, None]
            a = adv.flatten()[ids]
            st.advantages[0] = ((a - a.mean()) / (a.std() + 1e-8))[:, None]
            st.actions_log_prob[0] = logp.flatten()[ids, None]
            if self.cfg.ppo.overlap:  # the adaptive rate must see this update's step, not the lag (train/overlap.py)
                mu, sd, start_logp = start_policy(alg.actor, o, st.actions[0])
                st.distribution_params = (mu[None], sd[None])
                if self.cfg.ppo.overlap_ratio == "start":  # the ratio starts at 1, the lag's weight dropped
                    st.actions_log_prob[0] = start_logp.reshape(-1, 1)
            else:
                st.distribution_params = (mean.flatten(0, 1)[ids][None], std.flatten(0, 1)[ids][None])
            st.step = 1
            alg.storage = st
            alg.train_mode()
            out = alg.update()
            out["learning_rate"] = alg.learning_rate
            out["action_std"] = float(alg.actor.distribution.std_param.detach().mean())
            losses.append(out)
        return losses

    # ------------------------------------------------------------------ logging
    def _metrics(self, rewards, skill, counts, term_sums, ep_logs, losses, sps, collect_s, learn_s) -> dict:
        env = self.env
        row = {
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "wall_s": round(self.wall_s, 2),
            "env_steps_per_s": sps,
            "collect_s": collect_s,
            "learn_s": learn_s,
            "mean_reward": rewards.mean().item(),
            "body_dist_limit": env.body_dist_limit,
            "penalty_scale": env.penalty_scale,
        }
        n_ep = sum(e["_n"] for e in ep_logs)
        if n_ep:
            for k in ep_logs[0]:
                if k != "_n":
                    self._episode_stats[k] = sum(e[k] * e["_n"] for e in ep_logs) / n_ep
        row["episodes_done"] = n_ep
        row["skill_switches"] = self._switches
        row["mean_episode_length"] = self._episode_stats.get("length", float("nan"))
        for k, v in self._episode_stats.items():
            if k != "length":
                row[f"episode/{k}"] = v
        means = term_sums / counts.clamp(min=1)[:, None]
        w = self.cfg.rewards.weights
        weights = torch.tensor([w[k] for k in TRACKING_TERMS], device=self.device)
        tracking = (means * weights).sum(-1) / weights.sum()  # weighted mean of the exp terms, in [0, 1]
        seen = counts > 0
        row["mean_tracking"] = float((tracking[seen] * counts[seen]).sum() / counts[seen].sum())
        ts = env.target_sampler  # transitions into each skill: the share that failed before the next one
        into_fail, into = ts.failures.sum(0), ts.transitions.sum(0)
        for m, s in enumerate(self.skills):
            row[f"{s}/samples"] = int(counts[m])
            row[f"{s}/switch_fail_rate"] = float(into_fail[m] / into[m]) if into[m] > 0 else float("nan")
            row[f"{s}/tracking"] = float(tracking[m])
            row[f"{s}/reward"] = float(rewards.flatten()[skill.flatten() == m].mean()) if counts[m] else float("nan")
            for i, k in enumerate(TRACKING_TERMS):
                row[f"{s}/r_{k}"] = float(means[m, i])
            for k, v in losses[m].items():
                row[f"{s}/{k}"] = v
        return row

    def _open_logs(self, iterations: int) -> None:
        # ``iterations``: the total the run is heading for (a resume's ``--iterations`` counts from its start)
        self._log.write_config(
            {
                "config": {**self.cfg.to_dict(), "iterations": self.iteration + iterations},
                "skills": self.skills,
                **({"motions": self.motions_source} if self.motions_source else {}),
                "git_revision": git_revision(),
            }
        )

    def _write_row(self, row: dict) -> None:
        if self.dist.is_main:
            self._log.append(row, self.iteration)

    # ------------------------------------------------------------------ checkpoints
    def expert_checkpoint(self, m: int) -> dict:
        env, cfg, alg = self.env, self.cfg, self.algs[m]
        r = env.robot
        saved = alg.save()
        norm = alg.actor.obs_normalizer
        return {
            "version": 1,
            **saved,
            "iteration": self.iteration,
            "skill": self.skills[m],
            "clips": self._trained_clips[self.skills[m]],
            "obs_layout": env.obs_layout,
            "joint_names": list(r.joint_names),
            "kp": r.kp.tolist(),
            "kd": r.kd.tolist(),
            "action_scale": r.action_scale,
            "default_joint_pos": r.default_joint_pos.tolist(),
            "robot": r.variant,
            "gains": cfg.env.gains,
            "config": cfg.to_dict(),
            "git_revision": git_revision(),
            "actor_hidden_dims": list(cfg.ppo.actor_hidden_dims),
            "activation": cfg.ppo.activation,
            "obs_normalizer": {"mean": norm.mean.clone(), "std": norm.std.clone()}
            if cfg.ppo.obs_normalization
            else None,
            "sigma": {
                "terms": list(env.sigma.terms),
                "sigma": env.sigma.sigma[m].clone(),
                "ema": env.sigma.ema[m].clone(),
            },
            "learning_rate": alg.learning_rate,
        }

    def save(self) -> None:
        """One consistent snapshot: every expert's model_<it>.pt, then the runner state that points to them
        (rank 0 only: the networks are the same on every rank)."""
        if not self.dist.is_main:
            return
        env = self.env
        save_snapshot(
            self.run_dir,
            {skill: self.expert_checkpoint(m) for m, skill in enumerate(self.skills)},
            {
                "env_steps": self.env_steps,
                "wall_s": self.wall_s,
                **env.curriculum_state(),
                "sigma": env.sigma.state_dict(),
                "episode_stats": self._episode_stats,
                "torch_rng": torch.get_rng_state(),
                "env_rng": env.gen.get_state(),
                "sim_rng": env.sim.rng.bit_generator.state,
            },
            self.iteration,
        )

    def initialize_from(self, path: str | os.PathLike | None, per_skill: dict[str, str] | None = None) -> None:
        """Start the experts' actors from ``init_from``: one expert checkpoint for all, or a run folder;
        ``per_skill`` (``init_from_skills``) names the source of some skills instead.

        A run folder (one with ``experts/``) starts each expert from the expert of the same skill there
        (``latest.pt``, else the committed ``policy.pt``). Checkpoints must share joint order, actor
        observation layout, gains and MLP widths; the action noise is replaced by ``ppo.init_noise_std``
        and the critics start from the source's when they have this run's shape.
        """
        from rpgkit.policy.checkpoint import load_expert_checkpoint

        per_skill = dict(per_skill or {})
        unknown = sorted(set(per_skill) - set(self.skills))
        if unknown:
            raise RpgkitError(f"init_from_skills: unknown skills {unknown}; this run's skills: {self.skills}")
        if path is None and set(per_skill) != set(self.skills):
            missing = [s for s in self.skills if s not in per_skill]
            raise RpgkitError(f"init_from_skills names no source for {missing} and init_from is not set")
        sources = [_init_source(Path(per_skill.get(skill, path)), skill,
                                "init_from_skills" if skill in per_skill else "init_from")
                   for skill in self.skills]
        for alg, src in zip(self.algs, sources, strict=True):
            ck = load_expert_checkpoint(src)
            self._load_actor(alg, src, ck)
            self._load_critic(alg, ck)

    def _load_critic(self, alg, ck: dict) -> None:
        """The source's critic too, when it has one of this run's shape (full checkpoints; slim ones do not)."""
        state = ck.get("critic_state_dict")
        if state is None:
            return
        mine = alg.critic.state_dict()
        if set(state) == set(mine) and all(state[k].shape == mine[k].shape for k in mine):
            alg.critic.load_state_dict(state, strict=True)

    def _load_actor(self, alg, path: Path, ck: dict) -> None:
        env, pc = self.env, self.cfg.ppo
        checks = {
            "joint_names": (list(ck["joint_names"]), list(env.robot.joint_names)),
            "obs_layout.policy": (
                [tuple(x) for x in ck["obs_layout"]["policy"]],
                [tuple(x) for x in env.obs_layout["policy"]],
            ),
            "actor_hidden_dims": (list(ck["actor_hidden_dims"]), list(pc.actor_hidden_dims)),
            "kp": ([round(float(x), 6) for x in ck["kp"]], [round(float(x), 6) for x in env.robot.kp]),
        }
        for name, (theirs, ours) in checks.items():
            if theirs != ours:
                raise RpgkitError(
                    f"init_from {path}: field {name} differs from this run's ({theirs!r:.120} vs {ours!r:.120}); "
                    "the checkpoint must come from a run with the same robot, gains, observations and network"
                )
        state = dict(ck["actor_state_dict"])
        std_key = "distribution.std_param"
        state[std_key] = torch.full_like(alg.actor.state_dict()[std_key], pc.init_noise_std)
        alg.actor.load_state_dict(state, strict=True)

    def resume(self) -> None:
        """Load the run state of ``run_dir`` and the expert checkpoints its snapshot names."""
        st, cks = load_snapshot(self.run_dir, self.skills)  # checked: every expert at the state's iteration
        for m, skill in enumerate(self.skills):
            ck = cks[skill]
            self.algs[m].load(ck, None, strict=True)
            self.algs[m].learning_rate = ck.get("learning_rate", self.algs[m].learning_rate)
        env = self.env
        self.iteration, self.env_steps, self.wall_s = st["iteration"], st["env_steps"], st["wall_s"]
        env.load_curriculum_state(st)
        env.sigma.load_state_dict(st["sigma"])
        self._episode_stats = dict(st.get("episode_stats", {}))
        torch.set_rng_state(st["torch_rng"])
        env.gen.set_state(st["env_rng"])
        env.sim.rng.bit_generator.state = st["sim_rng"]
        if self.dist.rank > 0:  # the stored streams are rank 0's: the other ranks draw their own
            seq = np.random.SeedSequence((self.cfg.seed, self.dist.rank, self.iteration))
            a, b = seq.generate_state(2)
            torch.manual_seed(int(a))
            env.gen.manual_seed(int(b))
            env.sim.rng = np.random.default_rng(seq)


def _init_source(path: Path, skill: str, field: str) -> Path:
    """The checkpoint that starts ``skill``'s expert: ``path`` itself, or a run folder's expert of that skill."""
    from rpgkit.policy.checkpoint import folder_checkpoint

    if not (path / "experts").is_dir():
        return path
    f = folder_checkpoint(path / "experts" / skill)
    if f is None:
        have = sorted(p.name for p in (path / "experts").iterdir() if p.is_dir())
        raise RpgkitError(f"{field} {path}: no expert for skill {skill!r}; the run has {have}")
    return f


def train_experts(
    motions,
    run_dir: str | os.PathLike,
    cfg: TrainConfig,
    resume: bool = False,
    log: bool = True,
    max_wall_s: float | None = None,
) -> MultiExpertRunner:
    """Load ``motions`` (manifest, folder, file or list), build the env and train ``cfg.iterations``.

    With ``resume`` the run in ``run_dir`` continues from its latest checkpoints (the config stored
    there is used, with ``cfg.iterations`` more iterations). Under ``torchrun`` (``WORLD_SIZE`` > 1) this is
    one rank of a data-parallel run: its device is ``cuda:LOCAL_RANK`` (or the CPU, on gloo), its seed
    ``cfg.seed + RANK``, and ``cfg.num_envs`` are its own worlds.
    """
    from rpgkit.motionlib import MotionLib
    from rpgkit.train.env import TrackingEnv, training_library

    run_dir = Path(run_dir)
    if resume:
        stored = run_dir / "config.yaml"
        if not stored.is_file():
            raise RpgkitError(f"--resume: {stored} not found (nothing to resume in {run_dir})")
        data = yaml.safe_load(stored.read_text())
        cfg = TrainConfig.from_dict(data["config"], str(stored)).replace(iterations=cfg.iterations)
    elif (run_dir / "runner_state.pt").is_file():
        raise RpgkitError(f"{run_dir} already holds a run; pass --resume to continue it or choose another --out")
    dist = DistContext.from_env()
    if dist.enabled:
        cfg = cfg.replace(device=dist.init(cfg.device), seed=cfg.seed + dist.rank)
    log = log and dist.is_main
    torch.set_num_threads(cfg.torch_threads)
    env = TrackingEnv(training_library(MotionLib.load(motions, robot=cfg.robot, device=cfg.device), cfg), cfg)
    runner = MultiExpertRunner(env, cfg, run_dir, log=log, dist=dist)
    if isinstance(motions, (str, os.PathLike)):
        runner.motions_source = stored_path(motions, run_dir)  # resolves from any working directory
    if resume:
        runner.resume()
    elif cfg.init_from or cfg.init_from_skills:
        runner.initialize_from(cfg.init_from, cfg.init_from_skills)
    if cfg.feedforward_init and not resume:
        from rpgkit.train.warmstart import distill_reference_feedforward

        for skill, r in distill_reference_feedforward(runner, cfg.feedforward_init).items():
            if log:
                print(f"feed-forward warm start ({cfg.feedforward_init}) {skill}: action mse "
                      f"{r['mse_before']:.3f} -> {r['mse_after']:.3f} on {r['samples']} states")
    with saved_on_interrupt(runner, run_dir):
        runner.learn(cfg.iterations, max_wall_s=max_wall_s)
    env.close()
    dist.close()
    return runner
