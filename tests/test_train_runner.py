"""Multi-expert runner: per-expert acting and updates, GAE cuts, checkpoints, seeding, resume, CLI."""

from __future__ import annotations

import csv

import pytest
import torch
from _train_helpers import SAMPLE, tiny_cfg, two_skill_lib
from tensordict import TensorDict

from rpgkit.policy import load_expert, load_experts
from rpgkit.train.env import TrackingEnv
from rpgkit.train.runner import MultiExpertRunner, train_experts


@pytest.fixture(scope="module")
def lib():
    return two_skill_lib()


def make_runner(lib, tmp_path, **rpg):
    cfg = tiny_cfg(**rpg)
    env = TrackingEnv(lib, cfg)
    return MultiExpertRunner(env, cfg, tmp_path, log=False)


def params(module):
    return torch.cat([p.detach().flatten().clone() for p in module.parameters()])


def test_each_world_is_driven_by_its_skills_expert(lib, tmp_path):
    r = make_runner(lib, tmp_path)
    obs = r.env.get_observations()
    skill = torch.tensor([0, 1, 1, 0, 1, 0, 0, 1])
    actions, values, *_ = r.act(obs, skill, stochastic=False)
    for m, alg in enumerate(r.algs):
        ids = torch.nonzero(skill == m).flatten()
        torch.testing.assert_close(actions[ids], alg.actor(obs[ids]))
        torch.testing.assert_close(values[ids], alg.critic(obs[ids]).squeeze(-1))
    # the two experts are different networks, so the routing matters
    assert not torch.allclose(r.algs[0].actor(obs), r.algs[1].actor(obs))
    r.env.close()


def test_update_changes_only_the_active_expert(lib, tmp_path):
    r = make_runner(lib, tmp_path)
    T, N, J = 4, r.env.num_envs, r.env.num_actions
    g = torch.Generator().manual_seed(0)
    obs = TensorDict({k: torch.randn(T, N, d, generator=g) for k, d in r.obs_dims.items()}, batch_size=[T, N])
    skill = torch.zeros(T, N, dtype=torch.long)  # every transition came from expert 0
    before = [params(a.actor) + 0 for a in r.algs], [params(a.critic) for a in r.algs]
    values = torch.randn(T, N, generator=g)
    losses = r._update(
        obs,
        torch.randn(T, N, J, generator=g),
        values,
        values + torch.randn(T, N, generator=g),
        torch.randn(T, N, generator=g),
        torch.full((T, N), -20.0),
        torch.zeros(T, N, J),
        torch.ones(T, N, J),
        skill,
    )
    assert losses[1] == {} and "surrogate" in losses[0]
    assert not torch.equal(params(r.algs[0].actor), before[0][0])
    assert not torch.equal(params(r.algs[0].critic), before[1][0])
    assert torch.equal(params(r.algs[1].actor), before[0][1])
    assert torch.equal(params(r.algs[1].critic), before[1][1])
    r.env.close()


def test_gae_stops_at_switches_and_dones(lib, tmp_path):
    r = make_runner(lib, tmp_path)
    g, lam = r.cfg.ppo.gamma, r.cfg.ppo.lam
    rewards = torch.tensor([[1.0], [2.0], [3.0]])
    values = torch.tensor([[0.5], [0.25], [0.125]])
    cut = torch.tensor([[1.0], [0.0], [0.0]])  # the expert lost the world after step 0
    last = torch.tensor([1.0])
    ret, adv = r._gae(rewards, values, cut, last)
    assert adv[0, 0].item() == pytest.approx(1.0 - 0.5)  # nothing flows across the cut
    d2 = 3.0 + g * 1.0 - 0.125
    d1 = 2.0 + g * 0.125 - 0.25
    assert adv[2, 0].item() == pytest.approx(d2)
    assert adv[1, 0].item() == pytest.approx(d1 + g * lam * d2)
    torch.testing.assert_close(ret, adv + values)
    r.env.close()


def test_checkpoint_round_trip(lib, tmp_path):
    r = make_runner(lib, tmp_path)
    r.learn(1)
    experts = load_experts(tmp_path)
    assert list(experts) == ["punch", "punch_copy"]
    e = load_expert(tmp_path / "experts/punch/model_1.pt")
    obs = r.env.get_observations()
    torch.testing.assert_close(e(obs["policy"]), r.algs[0].actor(obs))
    assert e.obs_dim == 715 and e.num_actions == 23 and e.skill == "punch" and e.iteration == 1
    assert e.obs_layout["policy"][0] == ("joint_pos", 23) and sum(s for _, s in e.obs_layout["critic"]) == 836
    assert e.joint_names == r.env.robot.joint_names and e.action_scale == 0.25
    torch.testing.assert_close(e.kp, torch.as_tensor(r.env.robot.kp, dtype=torch.float32))
    torch.testing.assert_close(
        e.joint_targets(torch.zeros(1, 23))[0], torch.as_tensor(r.env.robot.default_joint_pos, dtype=torch.float32)
    )
    assert e.config["ppo"]["actor_hidden_dims"] == [32, 32] and e.robot == "g1_23dof"
    assert (tmp_path / "config.yaml").is_file() and (tmp_path / "tb").is_dir()
    slim = load_expert(tmp_path / "experts/punch/policy.pt")  # no critic/optimizer, same policy
    torch.testing.assert_close(slim(obs["policy"]), e(obs["policy"]))
    assert (tmp_path / "experts/punch/policy.pt").stat().st_size < (tmp_path / "experts/punch/latest.pt").stat().st_size
    rows = list(csv.DictReader((tmp_path / "metrics.csv").open()))
    assert len(rows) == 1 and float(rows[0]["env_steps"]) == 4 * 8
    r.env.close()


def test_same_seed_same_first_iterations(lib, tmp_path):
    out = []
    for k in range(2):
        r = make_runner(lib, tmp_path / f"run{k}")
        r.learn(2)
        rows = list(csv.DictReader((tmp_path / f"run{k}" / "metrics.csv").open()))
        out.append(
            (
                [(row["mean_reward"], row["mean_tracking"], row["punch/surrogate"]) for row in rows],
                params(r.algs[0].actor),
            )
        )
        r.env.close()
    assert out[0][0] == out[1][0]
    assert torch.equal(out[0][1], out[1][1])


def test_resume_continues_the_run(tmp_path):
    cfg = tiny_cfg()
    train_experts(SAMPLE, tmp_path, cfg, log=False)
    r = train_experts(SAMPLE, tmp_path, cfg, resume=True, log=False)
    import yaml

    # the run remembers its motions, so `train gating` / `deploy` need no --motions
    stored = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert stored["motions"] == str(SAMPLE)
    assert stored["config"]["iterations"] == 2  # the run's total, not the resume's one more
    assert r.iteration == 2 and (tmp_path / "experts/punch/model_2.pt").is_file()
    assert len(list(csv.DictReader((tmp_path / "metrics.csv").open()))) == 2
    from rpgkit.errors import RpgkitError

    with pytest.raises(RpgkitError, match="already holds a run"):
        train_experts(SAMPLE, tmp_path, cfg, log=False)


def test_cli_reports_bad_config_fields(tmp_path):
    from typer.testing import CliRunner

    from rpgkit.cli import app

    bad = tmp_path / "bad.yaml"
    bad.write_text("ppo: {learning_rat: 0.1}\n")
    res = CliRunner().invoke(
        app, ["train", "experts", "--motions", str(SAMPLE), "--out", str(tmp_path / "r"), "--config", str(bad)]
    )
    assert res.exit_code == 2
    assert "unknown field 'learning_rat'" in res.output and "learning_rate" in res.output


def test_wall_time_budget_stops_early(lib, tmp_path):
    r = make_runner(lib, tmp_path)
    r.learn(100, max_wall_s=0.0)
    assert r.iteration == 1 and (tmp_path / "experts/punch/latest.pt").is_file()
    r.env.close()


def test_init_from_starts_every_expert_from_one_actor(tmp_path):
    import dataclasses

    from rpgkit.errors import RpgkitError

    cfg = tiny_cfg()
    src = train_experts(SAMPLE, tmp_path / "src", cfg, log=False)
    src_actor = src.algs[0].actor
    ppo = dataclasses.replace(cfg.ppo, init_noise_std=0.25)
    init = str(tmp_path / "src/experts/punch/policy.pt")
    r = train_experts(
        two_skill_lib().motions, tmp_path / "dst", cfg.replace(iterations=0, init_from=init, ppo=ppo), log=False
    )
    obs = r.env.get_observations()
    for alg in r.algs:  # both experts act exactly like the source (weights and normalizer) ...
        torch.testing.assert_close(alg.actor(obs), src_actor(obs))
        # ... with the noise restarted at this run's init_noise_std
        torch.testing.assert_close(alg.actor.distribution.std_param.detach(), torch.full((23,), 0.25))
    wide = dataclasses.replace(cfg.ppo, actor_hidden_dims=(64, 32))
    with pytest.raises(RpgkitError, match=r"init_from .*actor_hidden_dims"):
        train_experts(SAMPLE, tmp_path / "bad", cfg.replace(init_from=init, ppo=wide), log=False)


def test_overlap_collects_with_frozen_copies_while_the_experts_learn(lib, tmp_path):
    import dataclasses

    cfg = tiny_cfg()
    cfg = cfg.replace(iterations=3, ppo=dataclasses.replace(cfg.ppo, overlap=True))
    r = train_experts(lib.motions, tmp_path, cfg, log=False)
    assert r.iteration == 3 and len(r.timings) == 3
    T, N = cfg.ppo.num_steps_per_env, cfg.num_envs
    assert r.env_steps == 4 * T * N  # the first rollout is collected before the loop
    # the frozen copies are refreshed from the live experts: same weights and normalizer after a refresh
    obs = r.env.get_observations()
    for (actor, critic), alg in zip(r._frozen_models(), r.algs, strict=True):
        torch.testing.assert_close(actor(obs), alg.actor(obs))
        torch.testing.assert_close(critic(obs), alg.critic(obs))
        assert actor is not alg.actor
    for row in r.timings:
        assert row["physics"] > 0 and row["learn_s"] > 0 and row["wall_s"] > 0
    r.env.close()


def test_overlap_adaptive_rate_measures_the_update_not_the_policy_lag(lib, tmp_path):
    """With ppo.overlap the rollout's policy is one update old; the adaptive schedule's KL must start at 0
    (this update's own step), while the clipped ratio keeps the behaviour policy's log-probabilities."""
    import dataclasses

    cfg = tiny_cfg()
    cfg = cfg.replace(iterations=3, ppo=dataclasses.replace(cfg.ppo, overlap=True, learning_rate=1e-3))
    first_kl: list[float] = []
    from rpgkit.train import runner as runner_mod

    real_update = runner_mod.PPO.update

    def spy(alg):
        kl = alg.actor.get_kl_divergence
        calls = []

        def record(old, new):
            k = kl(old, new)
            calls.append(float(k.mean()))
            return k

        alg.actor.get_kl_divergence = record
        try:
            return real_update(alg)
        finally:
            del alg.actor.get_kl_divergence
            first_kl.append(calls[0])

    import unittest.mock

    with unittest.mock.patch.object(runner_mod.PPO, "update", spy):
        r = train_experts(lib.motions, tmp_path, cfg, log=False)
    assert r.iteration == 3 and len(first_kl) >= 3
    # iterations 2 and 3 learn from rollouts of the previous weights: still no KL before the first step
    assert max(first_kl) < 1e-6, first_kl
    r.env.close()


def test_critic_learning_rate_is_held_while_the_schedule_moves_the_actors(lib, tmp_path):
    """ppo.critic_learning_rate: the critic's Adam group keeps its rate; the adaptive schedule moves the
    actor's (rsl-rl's learning_rate reads group 0); the run resumes with both groups."""
    import dataclasses

    from rpgkit.train.optim import CriticRateAdam

    cfg = tiny_cfg()
    cfg = cfg.replace(iterations=2, ppo=dataclasses.replace(cfg.ppo, learning_rate=1e-3, critic_learning_rate=3e-4))
    r = train_experts(lib.motions, tmp_path, cfg, log=False)
    for alg in r.algs:
        assert isinstance(alg.optimizer, CriticRateAdam)
        actor_group, critic_group = alg.optimizer.param_groups
        assert critic_group["lr"] == 3e-4
        assert alg.learning_rate == actor_group["lr"] != 1e-3  # the schedule moved it
        assert {id(p) for p in critic_group["params"]} == {id(p) for p in alg.critic.parameters()}
        assert {id(p) for p in actor_group["params"]} == {id(p) for p in alg.actor.parameters()}
    r.env.close()
    r = train_experts(lib.motions, tmp_path, cfg.replace(iterations=1), resume=True, log=False)
    assert r.iteration == 3 and all(a.optimizer.param_groups[1]["lr"] == 3e-4 for a in r.algs)
    r.env.close()


def test_critic_learning_rate_must_be_positive(tmp_path):
    from rpgkit.errors import RpgkitError
    from rpgkit.train.config import TrainConfig

    bad = tmp_path / "bad.yaml"
    bad.write_text("ppo:\n  critic_learning_rate: -1.0e-3\n")
    with pytest.raises(RpgkitError, match="critic_learning_rate"):
        TrainConfig.from_yaml(bad)
    ok = tmp_path / "ok.yaml"
    ok.write_text("ppo:\n  critic_learning_rate: null\n")
    assert TrainConfig.from_yaml(ok).ppo.critic_learning_rate is None


@pytest.mark.parametrize("ratio", ["behaviour", "start"])
def test_overlap_ratio_against_the_behaviour_or_the_start_policy(lib, tmp_path, ratio):
    """ppo.overlap_ratio: "start" stores the update-start policy's log-probabilities, so the first mini-batch's
    ratio is 1; "behaviour" keeps the lagged collector's, which differ once the experts have learnt."""
    import dataclasses

    from rpgkit.train import runner as runner_mod

    cfg = tiny_cfg()
    cfg = cfg.replace(iterations=3, ppo=dataclasses.replace(cfg.ppo, overlap=True, overlap_ratio=ratio,
                                                             learning_rate=1e-3))
    gaps: list[float] = []
    real_update = runner_mod.PPO.update

    def spy(alg):
        batch = alg.storage
        with torch.no_grad():
            alg.actor(batch.observations[0], stochastic_output=True)
            logp = alg.actor.get_output_log_prob(batch.actions[0])
        gaps.append(float((logp - batch.actions_log_prob[0, :, 0]).abs().max()))
        return real_update(alg)

    import unittest.mock

    with unittest.mock.patch.object(runner_mod.PPO, "update", spy):
        r = train_experts(lib.motions, tmp_path, cfg, log=False)
    r.env.close()
    later = gaps[len(r.algs):]  # rollouts collected by weights one update old
    if ratio == "start":
        assert max(gaps) < 1e-5, gaps
    else:
        assert max(later) > 1e-3, gaps


def test_overlap_ratio_names_the_valid_ratios(lib, tmp_path):
    import dataclasses

    from rpgkit.errors import RpgkitError

    cfg = tiny_cfg()
    cfg = cfg.replace(ppo=dataclasses.replace(cfg.ppo, overlap_ratio="lagged"))
    valid = r"valid: \['behaviour', 'start'\]"
    with pytest.raises(RpgkitError, match=r"ppo.overlap_ratio: unknown ratio 'lagged'; " + valid):
        MultiExpertRunner(TrackingEnv(lib, cfg), cfg, tmp_path, log=False)
