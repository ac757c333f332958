"""RPG randomization inside the env: transition rate, jump sizes, episode length rule, re-anchoring."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch
from _train_helpers import SAMPLE, tiny_cfg, two_skill_lib

from rpgkit.motionlib import MotionLib, load_motion
from rpgkit.tracking.frames import align_motion_state
from rpgkit.tracking.rotations import yaw_of
from rpgkit.train.env import TrackingEnv


@pytest.fixture(scope="module")
def lib():
    return two_skill_lib()


def hold_actions(env):
    """Actions that command the reference joints: keeps the robot up for a while."""
    return (env._ref.joint_pos - env.default_q) / env.robot.action_scale


def test_episode_length_is_the_sum_of_skill_durations(lib):
    env = TrackingEnv(lib, tiny_cfg())
    assert env.max_episode_length == math.ceil(float(lib.lengths.sum()) / 0.02)
    env.close()


def test_transition_rate_matches_p_trans_and_reanchors(lib):
    cfg = tiny_cfg(p_trans=0.25, p_jump=0.0)
    cfg = cfg.replace(num_envs=16)
    env = TrackingEnv(lib, cfg)
    switches = trials = 0
    for _ in range(40):
        near_end = env.ref_time + env.dt > lib.lengths[env.motion_id] + 1e-6
        _, _, dones, ex = env.step(hold_actions(env))
        ok = ~near_end & ~dones
        trials += int(ok.sum())
        switches += int((ex["switched"] & ok).sum())
        sw = ex["switched"]
        if sw.any():
            # The new reference restarts at frame 0, under the robot's root, with the robot's heading.
            assert torch.all(env.ref_time[sw] == 0)
            st = env.robot_state()
            first = align_motion_state(lib.query(env.motion_id, torch.zeros(16)), env.ref_yaw, env.ref_shift)
            torch.testing.assert_close(first.root_pos[sw, :2], st.root_pos[sw, :2], atol=1e-4, rtol=0)
            d = yaw_of(first.root_quat[sw]) - yaw_of(st.root_quat[sw])
            torch.testing.assert_close(torch.sin(d), torch.zeros_like(d), atol=1e-4, rtol=0)
    rate = switches / trials
    assert trials > 200
    assert abs(rate - 0.25) < 4 * math.sqrt(0.25 * 0.75 / trials), rate
    env.close()


def test_time_jumps_are_within_1_to_K(lib):
    env = TrackingEnv(lib, tiny_cfg(p_trans=0.0, p_jump=1.0, max_jump=3))
    seen = set()
    for _ in range(15):
        before = env.ref_time.clone()
        _, _, dones, ex = env.step(hold_actions(env))
        ok = ~dones & ~ex["switched"]
        k = torch.round((env.ref_time - before)[ok] / env.dt).long()
        seen |= set(k.tolist())
    assert seen == {1, 2, 3}
    env.close()


def test_no_randomization_in_the_baseline(lib):
    env = TrackingEnv(lib, tiny_cfg(enabled=False, p_trans=1.0, p_jump=1.0))
    skills = env.skill.clone()
    assert skills.tolist() == [i % 2 for i in range(8)]
    timeouts = 0
    for _ in range(30):
        before = env.ref_time.clone()
        _, _, dones, ex = env.step(hold_actions(env))
        assert not ex["switched"].any()
        torch.testing.assert_close(env.ref_time[~dones], before[~dones] + env.dt)
        assert torch.equal(env.skill, skills)  # every world keeps its skill, also after resets
        timeouts += int(ex["time_outs"].sum())
        env.ref_time[:] = torch.maximum(env.ref_time, lib.lengths[env.motion_id] - 0.1)  # reach clip ends
    assert timeouts > 0  # a baseline episode ends with its clip
    env.close()


def test_unknown_reward_weight_is_a_clear_error(lib):
    import dataclasses

    from rpgkit.errors import RpgkitError
    from rpgkit.train.rewards import RewardConfig

    cfg = tiny_cfg()
    w = {**RewardConfig().weights, "task_id": 2.0}
    cfg = dataclasses.replace(cfg, rewards=dataclasses.replace(cfg.rewards, weights=w))
    with pytest.raises(RpgkitError, match=r"unknown terms \['task_id'\]; valid terms: .*torque_diff"):
        TrackingEnv(lib, cfg)


def test_grounding_puts_the_support_foot_on_the_floor():
    from dataclasses import replace

    import numpy as np
    from _train_helpers import SAMPLE

    from rpgkit.motionlib import load_motion
    from rpgkit.motionlib.ground import STANDING_ANKLE_HEIGHT, ground_offset, grounded

    m = load_motion(SAMPLE).with_bodies()
    lifted = replace(m, root_pos=m.root_pos + [0, 0, 0.07], body_pos_w=m.body_pos_w + [0, 0, 0.07])
    g = grounded(lifted)
    assert ground_offset(g) == pytest.approx(0.0, abs=1e-9)
    assert g.meta["ground_offset_m"] == pytest.approx(ground_offset(lifted))
    np.testing.assert_allclose(g.root_pos[:, :2], m.root_pos[:, :2])
    feet = [list(g.body_names).index(n) for n in ("left_ankle_roll_link", "right_ankle_roll_link")]
    assert np.percentile(g.body_pos_w[:, feet, 2].min(1), 25) == pytest.approx(STANDING_ANKLE_HEIGHT)


def test_penalty_curriculum_scales_penalties_not_tracking(lib):
    import dataclasses

    sums = []
    for on in (True, False):
        cfg = tiny_cfg(p_trans=0.0, p_jump=0.0)
        cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, penalty_curriculum=on))
        env = TrackingEnv(lib, cfg)
        env.step(torch.ones(8, 23))
        sums.append({k: v.clone() for k, v in env.episode_sums.items()})
        assert env.penalty_scale == pytest.approx(0.1 if on else 1.0, rel=1e-3)
        env.close()
    torch.testing.assert_close(sums[0]["torque"], 0.1 * sums[1]["torque"], rtol=1e-3, atol=1e-9)
    torch.testing.assert_close(sums[0]["joint_pos"], sums[1]["joint_pos"])
    torch.testing.assert_close(sums[0]["termination"], sums[1]["termination"])


def test_adaptive_targets_send_transitions_to_the_pairs_that_fail():
    from rpgkit.train.sampling import TargetSampler

    s = TargetSampler(3, "adaptive", uniform_share=0.3, ema=0.5, floor=0.0, device="cpu")
    torch.testing.assert_close(s.probabilities(), torch.full((3, 3), 1 / 3))  # nothing seen yet: uniform
    for _ in range(10):  # out of skill 0: every pair gets 10 transitions; 0 -> 2 fails in half of them
        src = torch.zeros(30, dtype=torch.long)
        s.record_transitions(src, torch.arange(3).repeat(10))
        s.record_failures(torch.zeros(5, dtype=torch.long), torch.full((5,), 2))
        s.update()
    torch.testing.assert_close(s.failure_rates()[0], torch.tensor([0.0, 0.0, 0.5]), atol=1e-3, rtol=0)
    p = s.probabilities()
    torch.testing.assert_close(p[0], torch.tensor([0.1, 0.1, 0.8]), atol=1e-3, rtol=0)
    torch.testing.assert_close(p[1], torch.full((3,), 1 / 3))  # skill 1's transitions: no data, uniform
    g = torch.Generator().manual_seed(0)
    drawn = s.sample(torch.zeros(20000, dtype=torch.long), g)
    assert abs(float((drawn == 2).float().mean()) - 0.8) < 0.02
    # the state round-trips (resume) and an unknown mode names the valid ones
    t = TargetSampler(3, "adaptive", 0.3, 0.5, 0.0, "cpu")
    t.load_state_dict(s.state_dict())
    torch.testing.assert_close(t.probabilities(), p)
    with pytest.raises(Exception, match=r"rpg.target_sampling: unknown mode 'greedy'.*'uniform', 'adaptive'"):
        TargetSampler(3, "greedy", 0.3, 0.5, 0.0, "cpu")
    with pytest.raises(Exception, match=r"rpg.target_uniform_share: out of range, got 1.5"):
        TargetSampler(3, "adaptive", 1.5, 0.5, 0.0, "cpu")


def test_env_counts_failures_after_a_switch_as_the_pairs_not_the_start_bins(lib):
    cfg = tiny_cfg(p_trans=0.05, p_jump=0.0, target_sampling="adaptive", target_ema=1.0)
    env = TrackingEnv(lib, cfg.replace(num_envs=16))
    to_start_bins = []
    record = env.sampler.record_failures
    env.sampler.record_failures = lambda clips, times: (to_start_bins.append(len(clips)), record(clips, times))
    seen_switch_fail = seen_reset_fail = False
    for _ in range(80):
        came_from, skill = env.came_from.clone(), env.skill.clone()
        _, _, dones, ex = env.step(torch.zeros(16, env.num_actions))  # zero actions: the robot falls
        failed = ex["terminated"]
        after = failed & (came_from >= 0)
        assert to_start_bins.pop() == int((failed & ~after).sum())
        n_pair = int(env.target_sampler.failures.sum().round())  # ema 1: the last step's counts
        assert n_pair == int(after.sum())
        if after.any():
            seen_switch_fail = True
            for a, b in zip(came_from[after].tolist(), skill[after].tolist(), strict=True):
                assert env.target_sampler.failures[a, b] >= 1
        seen_reset_fail |= bool((failed & ~after).any())
        assert int(env.target_sampler.transitions.sum().round()) == int(ex["switched"].sum())
        # a world that switched remembers its source; a reset world has none
        assert torch.all(env.came_from[ex["switched"]] == skill[ex["switched"]])
        assert torch.all(env.came_from[dones] == -1)
    assert seen_switch_fail and seen_reset_fail
    assert set(env.curriculum_state()["target_sampler"]) == {"failures", "transitions"}
    env.close()


def test_switch_grace_ends_only_falls_just_after_a_transition(lib):
    import dataclasses

    cfg = tiny_cfg(p_trans=0.0, switch_grace=0.1)  # 5 control steps at 50 Hz
    cfg = cfg.replace(env=dataclasses.replace(cfg.env, termination="relative", point_dist_limit=0.3))
    env = TrackingEnv(lib, cfg)
    assert env.grace_steps == 5
    state = env.robot_state()
    assert not env._terminations(state).any()  # reset onto the reference
    # A reference 1 m to the side: every tracking check fires, a grace window lets the upright ones live.
    env._ref = dataclasses.replace(env._ref, body_pos=env._ref.body_pos + torch.tensor([1.0, 0.0, 0.0]))
    assert env._terminations(state).all()
    env.since_switch[:] = torch.tensor([1, 5, 6, 1, 3, 5, 1 << 30, 0])
    lying = state.root_pos.clone()
    lying[3, 2] = 0.2  # pelvis under env.fall_height: a fall, grace or not
    state = dataclasses.replace(state, root_pos=lying)
    assert env._terminations(state).tolist() == [False, False, True, True, False, False, True, False]
    env.close()
    with pytest.raises(Exception, match=r"rpg.switch_grace: must be >= 0"):
        TrackingEnv(lib, tiny_cfg(switch_grace=-1.0))


def test_switch_grace_counts_from_the_transition(lib):
    env = TrackingEnv(lib, tiny_cfg(p_trans=0.3, p_jump=0.0, switch_grace=0.1).replace(num_envs=16))
    for _ in range(30):
        before = env.since_switch.clone()
        _, _, dones, ex = env.step(hold_actions(env))
        sw = ex["switched"]
        assert torch.all(env.since_switch[sw] == 0)
        assert torch.all(env.since_switch[dones & ~sw] >= 1 << 30)
        kept = ~sw & ~dones
        assert torch.all(env.since_switch[kept] == before[kept] + 1)
    env.close()


def test_hold_target_plays_a_drawn_transitions_clip_to_its_end():
    # Two 1-s clips and p_trans 0.3: without the hold a world would switch again within a few steps of
    # every transition.
    m = load_motion(SAMPLE).cut(0.0, 1.0)
    lib = MotionLib([replace(m, skill="punch"), replace(m, skill="punch_copy")])
    env = TrackingEnv(lib, tiny_cfg(p_trans=0.3, p_jump=0.0, hold_target=True).replace(num_envs=16))
    held = torch.zeros(16, dtype=torch.bool)  # what the test expects env.holding to be
    drawn_switches = clip_end_switches = 0
    for _ in range(150):
        clip_end = env.ref_time + env.dt > lib.lengths[env.motion_id] - 1e-4
        _, _, dones, ex = env.step(hold_actions(env))
        sw = ex["switched"]
        # A held world switches only when its clip ends; a reset frees it.
        assert not torch.any(sw & held & ~clip_end)
        drawn_switches += int((sw & ~clip_end).sum())
        clip_end_switches += int((sw & clip_end).sum())
        held = torch.where(sw, ~clip_end, held) & ~(dones & ~sw)
        assert torch.equal(env.holding, held)
    assert drawn_switches > 10 and clip_end_switches > 10  # both kinds were exercised
    env.close()


def test_adaptive_switch_timing_leaves_a_clip_more_often_where_its_transitions_fail():
    from rpgkit.motionlib.schedulers import transition
    from rpgkit.train.sampling import SwitchTimeSampler

    lengths = torch.tensor([2.0, 1.0])  # clip 0: four 0.5 s bins; clip 1: two
    s = SwitchTimeSampler(lengths, 0.01, "adaptive", 0.5, uniform_share=0.3, ema=0.5, floor=0.0,
                          max_scale=4.0, device="cpu")
    torch.testing.assert_close(s.scales(), torch.tensor([[1.0, 1, 1, 1], [1, 1, 0, 0]]))  # no data: p_trans
    for _ in range(10):  # 8 transitions out of every bin of clip 0; half of those out of bin 2 fail
        times = torch.tensor([0.25, 0.75, 1.25, 1.75]).repeat(8)
        s.record_transitions(torch.zeros(32, dtype=torch.long), times)
        s.record_failures(torch.zeros(4, dtype=torch.long), torch.full((4,), 1.3))
        s.update()
    scale = s.scales()
    # rate 0.5 in bin 2, 0 elsewhere: w / mean(w) = 4 there, 0 elsewhere -> 0.3 + 0.7 * 4 = 3.1 and 0.3
    torch.testing.assert_close(scale[0], torch.tensor([0.3, 0.3, 3.1, 0.3]), atol=1e-3, rtol=0)
    assert float(scale[0].mean()) == pytest.approx(1.0, abs=1e-3)  # the clip's mean rate stays p_trans
    torch.testing.assert_close(scale[1], torch.tensor([1.0, 1.0, 0.0, 0.0]))  # clip 1: no data
    torch.testing.assert_close(s.probabilities(torch.tensor([0, 0]), torch.tensor([1.4, 0.1])),
                               torch.tensor([0.031, 0.003]), atol=1e-5, rtol=0)
    g = torch.Generator().manual_seed(0)
    n = 40000
    zeros = torch.zeros(n, dtype=torch.long)
    hard = transition(zeros, 2, s.probabilities(zeros, torch.full((n,), 1.4)), g)[0].float().mean()
    easy = transition(zeros, 2, s.probabilities(zeros, torch.full((n,), 0.1)), g)[0].float().mean()
    assert abs(float(hard) - 0.031) < 0.003 and abs(float(easy) - 0.003) < 0.0012
    with pytest.raises(Exception, match=r"p_trans must be a probability in \[0, 1\]"):
        transition(zeros[:2], 2, torch.tensor([0.5, 1.5]), g)
    capped = SwitchTimeSampler(lengths, 0.01, "adaptive", 0.5, 0.0, 0.5, 0.0, max_scale=2.0, device="cpu")
    capped.load_state_dict(s.state_dict())  # resume
    assert float(capped.scales()[0, 2]) == pytest.approx(2.0)
    uniform = SwitchTimeSampler(lengths, 0.01, "uniform", 0.5, 0.3, 0.5, 0.0, 4.0, "cpu")
    uniform.load_state_dict(s.state_dict())
    torch.testing.assert_close(uniform.scales()[0], torch.ones(4))
    with pytest.raises(Exception, match=r"rpg.switch_timing: unknown mode 'early'.*'uniform', 'adaptive'"):
        SwitchTimeSampler(lengths, 0.01, "early", 0.5, 0.3, 0.5, 0.0, 4.0, "cpu")


def test_env_records_where_its_transitions_left_and_which_failed(lib):
    cfg = tiny_cfg(p_trans=0.05, p_jump=0.0, switch_timing="adaptive", target_ema=1.0)
    env = TrackingEnv(lib, cfg.replace(num_envs=16))
    timer = env.switch_timer
    seen_fail = False
    for _ in range(80):
        motion, time_now = env.motion_id.clone(), env.ref_time.clone()
        left_motion, left_time, came_from = env.left_motion.clone(), env.left_time.clone(), env.came_from.clone()
        _, _, _, ex = env.step(torch.zeros(16, env.num_actions))  # zero actions: the robot falls
        sw = ex["switched"]
        expect = torch.zeros_like(timer.transitions)  # ema 1: the last step's counts
        for c, t in zip(motion[sw].tolist(), time_now[sw].tolist(), strict=True):
            expect[c, timer.bin_of(torch.tensor([c]), torch.tensor([t]))] += 1
        torch.testing.assert_close(timer.transitions, expect)
        after = ex["terminated"] & (came_from >= 0)
        fails = torch.zeros_like(timer.failures)
        for c, t in zip(left_motion[after].tolist(), left_time[after].tolist(), strict=True):
            fails[c, timer.bin_of(torch.tensor([c]), torch.tensor([t]))] += 1
        torch.testing.assert_close(timer.failures, fails)
        seen_fail |= bool(after.any())
    assert seen_fail
    assert set(env.curriculum_state()["switch_timer"]) == {"failures", "transitions"}
    env.close()
