"""Start-state sampling (uniform RSI vs failure-adaptive bins), relative terminations, per-skill init_from."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from _train_helpers import SAMPLE, tiny_cfg, two_skill_lib

from rpgkit.errors import RpgkitError
from rpgkit.train.env import TrackingEnv
from rpgkit.train.runner import train_experts
from rpgkit.train.sampling import StartSampler, StartSamplingConfig


def test_uniform_mode_covers_the_clip_evenly():
    s = StartSampler(torch.tensor([4.02, 2.02]), StartSamplingConfig(mode="uniform"), truncate=0.02, device="cpu")
    g = torch.Generator().manual_seed(0)
    t = s.sample(torch.zeros(20000, dtype=torch.long), g)
    assert float(t.min()) >= 0.0 and float(t.max()) <= 4.0 + 1e-6
    hist = torch.histc(t, bins=4, min=0.0, max=4.0) / len(t)
    torch.testing.assert_close(hist, torch.full((4,), 0.25), atol=0.02, rtol=0)


def test_adaptive_mode_moves_starts_towards_failures_and_just_before_them():
    cfg = StartSamplingConfig(mode="adaptive", bin_s=1.0, uniform_share=0.2, ema=0.5, kernel=(1.0, 0.5))
    s = StartSampler(torch.tensor([5.02, 3.02]), cfg, truncate=0.02, device="cpu")
    assert s.num_bins.tolist() == [5, 3]
    p0 = s.probabilities()
    torch.testing.assert_close(p0[0], torch.full((5,), 0.2))  # no failures yet: uniform
    torch.testing.assert_close(p0[1, :3], torch.full((3,), 1 / 3))
    assert float(p0[1, 3:].sum()) == 0.0  # bins past the clip's end are never drawn
    for _ in range(10):  # clip 0 fails again and again at 3.5 s
        s.record_failures(torch.tensor([0, 0]), torch.tensor([3.5, 3.6]))
        s.update()
    p = s.probabilities()[0]
    # bin 3 gets the failures (weight 1), bin 2 the spread (0.5), all bins the uniform share 0.2 / 5
    expected = 0.04 + 0.8 * torch.tensor([0.0, 0.0, 0.5, 1.0, 0.0]) / 1.5
    torch.testing.assert_close(p, expected, atol=1e-3, rtol=0)
    torch.testing.assert_close(s.probabilities()[1, :3], torch.full((3,), 1 / 3))  # the other clip is untouched
    g = torch.Generator().manual_seed(1)
    t = s.sample(torch.zeros(20000, dtype=torch.long), g)
    share = float(((t >= 3.0) & (t < 4.0)).float().mean())
    assert share == pytest.approx(float(expected[3]), abs=0.02)
    # the statistics survive a save/load (resume) and are dropped for another clip set
    s2 = StartSampler(torch.tensor([5.02, 3.02]), cfg, truncate=0.02, device="cpu")
    s2.load_state_dict(s.state_dict())
    torch.testing.assert_close(s2.probabilities(), s.probabilities())
    s3 = StartSampler(torch.tensor([9.02]), cfg, truncate=0.02, device="cpu")
    s3.load_state_dict(s.state_dict())
    torch.testing.assert_close(s3.probabilities()[0, :9], torch.full((9,), 1 / 9))


def test_unknown_sampling_mode_lists_the_valid_ones():
    with pytest.raises(RpgkitError, match=r"unknown mode 'fancy'.*'uniform', 'adaptive'"):
        StartSampler(torch.tensor([2.0]), StartSamplingConfig(mode="fancy"), 0.02, "cpu")


def _env(**env):
    cfg = tiny_cfg(enabled=False)
    cfg = cfg.replace(env=dataclasses.replace(cfg.env, **env), sampling=StartSamplingConfig(mode="adaptive"))
    return TrackingEnv(two_skill_lib(), cfg)


def test_relative_termination_checks_anchor_height_orientation_and_end_effectors():
    env = _env(termination="relative", push=False)
    ref = env._ref
    s = env.robot_state()
    # start on the reference: nothing terminates
    s = dataclasses.replace(s, body_pos=ref.body_pos.clone(), body_quat=ref.body_quat.clone())
    assert not env._terminations(s).any()
    pos = ref.body_pos.clone()
    pos[0, env.anchor_id, 2] += 0.3  # torso 0.3 m too high
    pos[1, env.ee_ids[2], 2] -= 0.3  # left hand 0.3 m too low
    pos[2, env.ee_ids[0], :2] += 0.5  # a foot 0.5 m off sideways: height is all that counts
    quat = ref.body_quat.clone()
    quat[3, env.anchor_id] = torch.tensor([0.0, 1.0, 0.0, 0.0])  # torso upside down
    out = env._terminations(dataclasses.replace(s, body_pos=pos, body_quat=quat))
    assert out[:4].tolist() == [True, True, False, True] and not out[4:].any()
    env.close()


def test_point_distance_limit_catches_sideways_drift_of_the_checked_points():
    env = _env(termination="relative", push=False, point_dist_limit=0.4)
    ref = env._ref
    s = env.robot_state()
    pos = ref.body_pos.clone()
    pos[0, env.ee_ids[0], :2] += torch.tensor([0.3, 0.3])  # a foot 0.42 m off sideways, its height exact
    pos[1, env.anchor_id, 0] += 0.35  # the torso 0.35 m off: inside the limit
    pos[2, env.ee_ids[3], 1] -= 0.45  # right hand 0.45 m off sideways
    other = [i for i in range(pos.shape[1]) if i not in env.check_ids.tolist()][0]
    pos[3, other, 0] += 1.0  # a point the rule does not check (the evaluator's points only)
    s = dataclasses.replace(s, body_pos=pos, body_quat=ref.body_quat.clone())
    out = env._terminations(s)
    assert out[:4].tolist() == [True, False, True, False] and not out[4:].any()
    env.close()
    with pytest.raises(RpgkitError, match=r"env.point_dist_limit: must be > 0"):
        _env(termination="relative", point_dist_limit=0.0)


def test_relative_termination_names_are_checked():
    with pytest.raises(RpgkitError, match=r"unknown tracked point 'left_wrist'"):
        _env(termination="relative", end_effectors=("left_wrist",))
    with pytest.raises(RpgkitError, match=r"unknown rule 'strict'"):
        _env(termination="strict")


def test_failures_steer_the_env_resets_into_the_failing_bin():
    env = _env(termination="relative", reset_joint_noise=0.1)
    for _ in range(20):
        env.sampler.record_failures(torch.tensor([0]), torch.tensor([0.5]))
        env.sampler.update()
    ids = torch.arange(env.num_envs)
    env._reset(ids)
    m0 = env.motion_id == 0
    assert m0.any() and (env.ref_time[m0] < 1.0).float().mean() > 0.6
    # reset noise: joints start off the reference by at most the noise
    q = torch.from_numpy(env.sim.joint_pos).float()
    ref_q = env.lib.query(env.motion_id, env.ref_time).joint_pos
    d = (q - ref_q).abs()
    assert float(d.max()) <= 0.1 + 1e-4 and float(d.mean()) > 0.02
    env.close()


def test_init_from_a_run_folder_starts_each_skill_from_its_own_expert(tmp_path):
    cfg = tiny_cfg()
    src = train_experts(two_skill_lib().motions, tmp_path / "src", cfg.replace(iterations=2), log=False)
    init = cfg.replace(iterations=0, init_from=str(tmp_path / "src"))
    dst = train_experts(two_skill_lib().motions, tmp_path / "dst", init, log=False)
    obs = dst.env.get_observations()
    for a, b in zip(src.algs, dst.algs, strict=True):
        torch.testing.assert_close(b.actor(obs), a.actor(obs))
    assert not torch.allclose(src.algs[0].actor(obs), src.algs[1].actor(obs))  # the experts differ, so it matters
    (tmp_path / "other_run/experts/kick").mkdir(parents=True)
    with pytest.raises(RpgkitError, match=r"no expert for skill 'punch'; the run has \['kick'\]"):
        train_experts(SAMPLE, tmp_path / "bad", cfg.replace(init_from=str(tmp_path / "other_run")), log=False)


def test_init_from_skills_grafts_one_skill_from_another_run(tmp_path):
    """init_from_skills overrides init_from for the skills it names (a single-clip ablation's expert
    grafted into a multi-skill run); an unknown skill lists the run's skills."""
    cfg = tiny_cfg()
    a = train_experts(two_skill_lib().motions, tmp_path / "a", cfg.replace(iterations=1), log=False)
    b = train_experts(two_skill_lib().motions, tmp_path / "b", cfg.replace(iterations=1, seed=7), log=False)
    init = cfg.replace(iterations=0, init_from=str(tmp_path / "a"),
                       init_from_skills={"punch_copy": str(tmp_path / "b")})
    dst = train_experts(two_skill_lib().motions, tmp_path / "dst", init, log=False)
    assert dst.skills == ["punch", "punch_copy"]
    obs = dst.env.get_observations()
    torch.testing.assert_close(dst.algs[0].actor(obs), a.algs[0].actor(obs))
    torch.testing.assert_close(dst.algs[1].actor(obs), b.algs[1].actor(obs))
    assert not torch.allclose(a.algs[1].actor(obs), b.algs[1].actor(obs))  # the two sources differ
    bad = cfg.replace(init_from=str(tmp_path / "a"), init_from_skills={"kick": str(tmp_path / "b")})
    with pytest.raises(RpgkitError, match=r"init_from_skills: unknown skills \['kick'\]; "
                                          r"this run's skills: \['punch', 'punch_copy'\]"):
        train_experts(two_skill_lib().motions, tmp_path / "bad", bad, log=False)
    partial = cfg.replace(init_from_skills={"punch": str(tmp_path / "b")})
    with pytest.raises(RpgkitError, match=r"names no source for \['punch_copy'\] and init_from is not set"):
        train_experts(two_skill_lib().motions, tmp_path / "bad2", partial, log=False)


def test_feedforward_warm_start_aims_the_arms_at_the_reference(tmp_path):
    from rpgkit.train.warmstart import JOINT_GROUPS, _slice_of, distill_reference_feedforward

    cfg = tiny_cfg().replace(num_envs=16)
    r = train_experts(two_skill_lib().motions, tmp_path / "run", cfg.replace(iterations=0), log=False)
    env = r.env
    report = distill_reference_feedforward(r, "upper", rollouts=3, epochs=40, batch_size=128)
    assert set(report) == {"punch", "punch_copy"}
    for v in report.values():  # the arm targets were far from the fresh actors' outputs; now they are learnt
        assert v["mse_after"] < 0.2 * v["mse_before"]
    obs = env.get_observations()  # fresh states: arms follow the reference, legs keep the actor's own action
    a = r.act(obs, env.skill, stochastic=False)[0]
    ref = obs["policy"][:, _slice_of(env.obs_layout["policy"], "ref_joint_pos")] / env.robot.action_scale
    arms = list(JOINT_GROUPS["upper"])
    assert float((a[:, arms] - ref[:, arms]).abs().mean()) < 0.25 * float(ref[:, arms].abs().mean())
    with pytest.raises(RpgkitError, match=r"unknown joint group 'hands'.*\['all', 'upper'\]"):
        distill_reference_feedforward(r, "hands")
    env.close()


def test_init_from_full_checkpoints_brings_the_critics_too(tmp_path):
    cfg = tiny_cfg()
    src = train_experts(two_skill_lib().motions, tmp_path / "src", cfg.replace(iterations=2), log=False)
    dst = train_experts(two_skill_lib().motions, tmp_path / "dst",
                        cfg.replace(iterations=0, init_from=str(tmp_path / "src")), log=False)
    obs = dst.env.get_observations()
    for a, b in zip(src.algs, dst.algs, strict=True):
        torch.testing.assert_close(b.critic(obs), a.critic(obs))
