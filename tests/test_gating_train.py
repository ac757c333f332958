"""Gating training end to end on a tiny run: frozen experts stay bit-identical, bundle, logs, resume."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from test_gating_policy import expert_checkpoint

from rpgkit.errors import RpgkitError
from rpgkit.motionlib import load_motion
from rpgkit.policy.gating import load_gated_bundle
from rpgkit.train.config import TrainConfig
from rpgkit.train.gating_runner import GATING_REWARD_WEIGHTS, GatingConfig, train_gating

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def expert_run(tmp_path_factory, robot23):
    """An expert run folder as `rpgkit train experts` writes it: two skills on the shipped sample clip."""
    root = tmp_path_factory.mktemp("experts")
    punch = load_motion(REPO / "datasets/samples/punch_keyframed.npz")
    slow = replace(punch, fps=punch.fps / 2, skill="slow_punch")  # a second skill: the same clip, half speed
    punch.save(root / "punch.npz")
    slow.save(root / "slow_punch.npz")
    (root / "motions.yaml").write_text(
        yaml.safe_dump(
            {"motions": [{"file": "punch.npz", "skill": "punch"}, {"file": "slow_punch.npz", "skill": "slow_punch"}]}
        )
    )
    cfg = TrainConfig().replace(num_envs=4)
    cfg = cfg.replace(env=replace(cfg.env, num_threads=1, self_collision=False, gains="asap", default_pose="asap"))
    (root / "config.yaml").write_text(
        yaml.safe_dump(
            {"config": cfg.to_dict(), "skills": ["punch", "slow_punch"], "motions": str(root / "motions.yaml")}
        )
    )
    for i, s in enumerate(("punch", "slow_punch")):
        (root / "experts" / s).mkdir(parents=True)
        torch.save(expert_checkpoint(s, i, robot23), root / "experts" / s / "latest.pt")
    return root


def _cfg(ppo: dict | None = None, **kw) -> GatingConfig:
    cfg = GatingConfig.from_dict({"num_envs": 4, "iterations": 2, "save_interval": 1, **kw})
    small = dict(num_steps_per_env=8, num_mini_batches=2, num_learning_epochs=2, actor_hidden_dims=(32,),
                 critic_hidden_dims=(32,))
    return cfg.replace(ppo=replace(cfg.ppo, **{**small, **(ppo or {})}))


def test_gating_trains_only_the_gate_and_resumes(expert_run, tmp_path):
    out = tmp_path / "gating_run"
    before = {
        s: torch.load(expert_run / "experts" / s / "latest.pt", weights_only=False)["actor_state_dict"]
        for s in ("punch", "slow_punch")
    }
    runner = train_gating(expert_run, out, _cfg(), log=False)
    assert runner.iteration == 2
    # experts unchanged, bit for bit, inside the trained policy
    for e in runner.policy.experts:
        for k, v in e.actor.state_dict().items():
            assert torch.equal(v, before[e.skill][k]), (e.skill, k)
    # ... while the gate did move away from its uniform start
    assert float(runner.policy.gate.mlp[-1].weight.detach().abs().sum()) > 0
    rows = (out / "metrics.csv").read_text().splitlines()
    assert len(rows) == 3 and "mean_task_reward" in rows[0] and "smooth_loss" in rows[0]
    policy, meta = load_gated_bundle(out / "gating" / "latest.pt")
    assert policy.skills == ("punch", "slow_punch") and len(meta["motions"]) == 2
    obs = torch.cat([torch.zeros(1, policy.obs_dim), policy.task_onehot(torch.tensor([0]))], dim=-1)
    a, w = policy(obs)
    assert torch.isfinite(a).all() and torch.allclose(w[:, :2].sum(-1), torch.ones(1))
    with pytest.raises(RpgkitError, match="--resume"):
        train_gating(expert_run, out, _cfg(), log=False)
    runner.env.penalty_scale, runner.env.body_dist_limit = 0.37, 0.91  # a curriculum state to continue from
    runner.save()
    again = train_gating(expert_run, out, _cfg(iterations=1), resume=True, log=False)
    # the env's curricula continue from the saved state (8 more steps move them by < 0.1 %), not from the start
    assert again.env.penalty_scale == pytest.approx(0.37, rel=1e-3)
    assert again.env.body_dist_limit == pytest.approx(0.91, rel=1e-3)
    rows3 = list(csv.DictReader((out / "metrics.csv").open()))
    assert float(rows3[-1]["penalty_scale"]) == pytest.approx(0.37, rel=1e-3)
    assert again.iteration == 3 and len((out / "metrics.csv").read_text().splitlines()) == 4
    import yaml

    assert yaml.safe_load((out / "config.yaml").read_text())["gating"]["iterations"] == 3  # the total
    # the committable policy.pt: the same gate and experts, without the training state
    slim = torch.load(out / "gating" / "policy.pt", weights_only=False)
    assert "training_state" not in slim and slim["iteration"] == 3
    policy3, _ = load_gated_bundle(out / "gating" / "policy.pt")
    torch.testing.assert_close(policy3(obs)[0], load_gated_bundle(out / "gating" / "latest.pt")[0](obs)[0])
    stored = yaml.safe_load((out / "config.yaml").read_text())
    assert stored["experts"] == str(expert_run) and stored["motions"] == str(expert_run / "motions.yaml")


def test_gating_over_a_committed_expert_run(expert_run, tmp_path):
    """A fresh clone has only each expert's slim policy.pt (latest.pt is git-ignored): gating still works."""
    import shutil

    from rpgkit.policy.checkpoint import write_policy_file

    slim_run = tmp_path / "experts"
    shutil.copytree(expert_run, slim_run)
    for s in ("punch", "slow_punch"):
        ck = torch.load(slim_run / "experts" / s / "latest.pt", weights_only=False)
        write_policy_file(ck, slim_run / "experts" / s / "policy.pt")
        (slim_run / "experts" / s / "latest.pt").unlink()
    runner = train_gating(slim_run, tmp_path / "g", _cfg(iterations=1), log=False)
    assert runner.policy.skills == ("punch", "slow_punch")


def test_gating_config_and_errors(expert_run, tmp_path):
    assert GATING_REWARD_WEIGHTS["torque_diff"] == -0.5 and GATING_REWARD_WEIGHTS["body_pos"] == 0.6
    with pytest.raises(RpgkitError, match=r"unknown names \['smoothness'\]"):
        GatingConfig.from_dict({"reward_weights": {"smoothness": 1.0}})
    with pytest.raises(RpgkitError, match=r"gating config.rewards.weights: unknown names \['smoothness'\]"):
        GatingConfig.from_dict({"rewards": {"weights": {"smoothness": 1.0}}})
    with pytest.raises(RpgkitError, match="valid fields: .*desired_kl"):
        GatingConfig.from_dict({"ppo": {"kl": 0.1}})
    with pytest.raises(RpgkitError, match="valid fields"):
        GatingConfig.from_dict({"gate_size": 3})
    with pytest.raises(RpgkitError, match="has no expert"):
        train_gating(expert_run, tmp_path / "x", _cfg(), skills=["punch", "kick"], log=False)
    with pytest.raises(RpgkitError, match="no config.yaml"):
        train_gating(tmp_path, tmp_path / "y", _cfg(), log=False)
    assert np.isclose(GatingConfig().smooth_coef, 0.1)


def test_old_flat_gating_configs_still_load():
    """Run folders and YAMLs written before GatingConfig nested PPOConfig / RewardConfig (flat fields)."""
    saved = yaml.safe_load((REPO / "runs/rpg_gate_stand/config.yaml").read_text())["gating"]
    cfg = GatingConfig.from_dict(saved, "runs/rpg_gate_stand/config.yaml")
    assert cfg.num_envs == 128 and cfg.iterations == 1000 and cfg.smooth_coef == 0.1
    assert cfg.ppo.actor_hidden_dims == (256, 128) and cfg.ppo.critic_hidden_dims == (256, 128, 64)
    assert cfg.ppo.init_noise_std == 1.0 and cfg.ppo.desired_kl == 0.05 and cfg.ppo.num_learning_epochs == 3
    assert cfg.ppo.learning_rate == 3e-4 and cfg.ppo.entropy_coef == 0.0
    assert cfg.rewards.weights["torque_diff"] == -5e-4 and cfg.rewards.weights["body_pos"] == 0.6
    # the nested form round-trips, and a partial nested mapping keeps the gate's own PPO defaults
    assert GatingConfig.from_dict(cfg.to_dict()) == cfg
    partial = GatingConfig.from_dict({"ppo": {"learning_rate": 1e-3}})
    assert partial.ppo.learning_rate == 1e-3 and partial.ppo.init_noise_std == 0.5 and partial.ppo.entropy_coef == 0
    assert partial.rewards.weights == GATING_REWARD_WEIGHTS
    bench = GatingConfig.from_yaml(REPO / "benchmarks/gating_cpu.yaml")
    assert bench.ppo.critic_hidden_dims == (256, 128, 64) and bench.rewards.weights["torque_diff"] == -5e-4


def test_batched_experts_match_each_expert(robot23):
    from rpgkit.policy.checkpoint import ExpertPolicy
    from rpgkit.policy.gating import GatedPolicy
    from rpgkit.train.gate_env import BatchedExperts

    cks = [expert_checkpoint(s, i, robot23) for i, s in enumerate(("a", "b", "c"))]
    for i, ck in enumerate(cks):  # non-trivial observation normalizers
        g = torch.Generator().manual_seed(i)
        sd = ck["actor_state_dict"]
        sd["obs_normalizer._mean"] = torch.randn(sd["obs_normalizer._mean"].shape, generator=g)
        sd["obs_normalizer._std"] = 0.5 + torch.rand(sd["obs_normalizer._std"].shape, generator=g)
    pol = GatedPolicy([ExpertPolicy(c) for c in cks])
    obs = torch.randn(17, pol.obs_dim, generator=torch.Generator().manual_seed(5))
    want = pol.expert_actions(obs)
    got = BatchedExperts(pol)(obs)
    assert got.shape == (17, 3, 23)
    torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)
    assert not torch.allclose(want[:, 0], want[:, 1])  # different experts, so the stacking order matters


def test_smoothness_loss_is_the_mean_weight_change_of_samples_with_a_predecessor():
    from tensordict import TensorDict

    from rpgkit.train.gating_runner import GateModel, SmoothnessLoss

    g = torch.Generator().manual_seed(0)
    D, M, B = 6, 3, 5
    obs = TensorDict({"gate": torch.randn(B, D + M, generator=g), "gate_prev": torch.randn(B, D + M, generator=g),
                      "prev_ok": torch.tensor([[1.0], [1.0], [0.0], [1.0], [0.0]])}, batch_size=[B])
    actor = GateModel(obs, D, M, (16,), "elu", 0.5)
    with torch.no_grad():
        actor.mlp[-1].weight.normal_(generator=g)  # not the uniform start, so the weights differ per input
        actor.obs_normalizer._mean.normal_(generator=g)
    actor(obs, stochastic_output=True)

    class Batch:
        observations = obs

    loss = SmoothnessLoss(0.1).compute_loss(actor, Batch, B)
    w, w_prev = actor.weights(obs["gate"]), actor.weights(obs["gate_prev"])
    per = ((w - w_prev) ** 2).sum((-1, -2))
    torch.testing.assert_close(loss, per[[0, 1, 3]].mean())
    assert loss.requires_grad and float(loss.detach()) > 0
    # what the bundle stores computes the same weights
    from rpgkit.policy.gating import GatingNetwork

    gate = GatingNetwork(D + M, M, (16,))
    actor.to_gate(gate)
    torch.testing.assert_close(gate(obs["gate"]), w)


def test_gating_trains_with_overlap_and_old_runs_resume(expert_run, tmp_path):
    """ppo.overlap: frozen copies collect while PPO learns; a run of the former runner's format resumes."""
    runner = train_gating(expert_run, tmp_path / "ov", _cfg(ppo={"overlap": True}), log=False)
    assert runner.iteration == 2 and float(runner.policy.gate.mlp[-1].weight.detach().abs().sum()) > 0
    row = list(csv.DictReader((tmp_path / "ov" / "metrics.csv").open()))[-1]
    assert float(row["smooth_loss"]) >= 0 and float(row["learn_s"]) > 0
    # a second learn() call: the previous call's last rollout (never learnt from) must not overflow a storage
    runner.learn(1)
    assert runner.iteration == 3
    # rewrite its latest.pt as the former runner wrote it (own PPO state), then resume it
    from rpgkit.policy.gating import read_bundle

    latest = tmp_path / "ov" / "gating" / "latest.pt"
    b = read_bundle(latest)
    st = b["training_state"]
    actor_sd, critic_sd = st.pop("actor_state_dict"), st.pop("critic_state_dict")
    st.pop("format")
    mean = actor_sd["obs_normalizer._mean"][0]
    st["log_std"] = actor_sd["distribution.log_std_param"]
    st["gate_norm"] = (mean, actor_sd["obs_normalizer._var"][0], 1000.0)
    st["critic_norm"] = (critic_sd["obs_normalizer._mean"][0], critic_sd["obs_normalizer._var"][0], 1000.0)
    st["critic_state_dict"] = {k[len("mlp."):]: v for k, v in critic_sd.items() if k.startswith("mlp.")}
    b.pop("_path")
    torch.save(b, latest)
    again = train_gating(expert_run, tmp_path / "ov", _cfg(iterations=1, ppo={"overlap": True}), resume=True,
                         log=False)
    assert again.iteration == 4


def test_the_gate_tracks_the_clips_grounded_as_its_experts_were_trained(expert_run):
    """The experts' trainer grounds each clip (``env.ground_reference``); the gate's env and bundle must see the
    same reference, not the raw file (ASAP's jump floats 6.8 cm above what the experts tracked)."""
    from rpgkit.motionlib.ground import ground_offset
    from rpgkit.train.gating_runner import build_gating_env

    raw = load_motion(REPO / "datasets/samples/punch_keyframed.npz").with_bodies()
    dz = ground_offset(raw)
    assert abs(dz) > 1e-3  # the check below could not tell grounded from raw otherwise
    env, _, _, motions, _ = build_gating_env(expert_run, _cfg())
    try:
        for m in (env.lib.motions[0], motions[0]):
            np.testing.assert_allclose(m.root_pos[:, 2], raw.root_pos[:, 2] + dz, atol=1e-6)
            np.testing.assert_allclose(m.meta["ground_offset_m"], dz, atol=1e-9)
    finally:
        env.close()


def test_physics_threads_override_the_expert_runs_and_default_to_them(expert_run):
    """``physics_threads`` sets the gating env's simulation threads (1 leaves a core to an overlapped update);
    unset, the env keeps the expert run's ``env.num_threads``."""
    from rpgkit.train.gating_runner import build_gating_env

    stored = yaml.safe_load((expert_run / "config.yaml").read_text())["config"].get("env", {}).get("num_threads")
    for threads, expected in ((None, stored), (1, 1), (2, 2)):
        env = build_gating_env(expert_run, _cfg(physics_threads=threads))[0]
        try:
            assert env.cfg.env.num_threads == expected
            if expected is not None:
                assert env.sim.num_threads == expected
        finally:
            env.close()
    with pytest.raises(RpgkitError, match=r"gating.yaml: field 'physics_threads' = 0 must be >= 1"):
        GatingConfig.from_dict({"physics_threads": 0}, "gating.yaml")


def test_a_gate_stores_its_experts_motions_relative_to_its_own_folder(expert_run, tmp_path):
    """An expert run stores its motions relative to itself (as `rpgkit train experts` does); the gate's
    config.yaml must re-store them relative to the gate's folder, not as the absolute path they resolved to."""
    import shutil

    from rpgkit.run_paths import resolve_stored

    experts = tmp_path / "runs" / "experts_run"
    shutil.copytree(expert_run, experts)
    run = yaml.safe_load((experts / "config.yaml").read_text())
    run["motions"] = "motions.yaml"
    (experts / "config.yaml").write_text(yaml.safe_dump(run))
    out = tmp_path / "runs" / "gates" / "g"
    train_gating(experts, out, _cfg(iterations=1), log=False)
    stored = yaml.safe_load((out / "config.yaml").read_text())["motions"]
    assert stored == "../../experts_run/motions.yaml"
    assert Path(resolve_stored(stored, out)).resolve() == (experts / "motions.yaml").resolve()
    again = train_gating(experts, out, _cfg(iterations=1), resume=True, log=False)
    assert again.iteration == 2
    assert yaml.safe_load((out / "config.yaml").read_text())["motions"] == stored
