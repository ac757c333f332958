"""The motion-tracking env for RPG expert training (rsl-rl-lib 5.x ``VecEnv``).

One env holds N simulated G1 worlds (``rpgkit.sim``), the reference motions of every skill
(``MotionLib``), and for each world its current skill (= the active expert), motion and reference time.
Per control step (50 Hz):

1. actions of the active experts -> PD targets ``q_default + 0.25 a`` -> ``decimation`` physics steps;
2. rewards against the reference frame the policy was shown, terminations (tilt, height, body
   distance with curriculum), time-outs at the episode length;
3. RPG randomization (``cfg.rpg``): the reference advances one step, or ``k ~ U{1..K}`` steps with
   probability ``p_jump``; with probability ``p_trans`` (and when a clip ends) the world switches to a
   skill ``m' ~ U(M)``: the reference restarts at that clip's frame 0, re-anchored under the robot's
   current root (yaw + xy), and the new skill's expert acts from the next step on (with
   ``rpg.hold_target``, a world switched by a draw is not drawn again until that clip ends). The episode lasts
   T_e = the sum of all skills' durations. With ``rpg.enabled=False`` (the baseline) every world keeps
   one skill (world i -> skill i mod M) and its episode ends with the clip;
4. resets of finished worlds by reference state initialization (a random time of a random clip of
   the world's skill), with per-world domain randomization re-drawn; observations.

``extras`` carries ``time_outs`` (N,), ``switched`` (N,) (the acting expert lost the world after
this step without a reset) and ``episode`` (per-term means of the episodes that ended).
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import fields

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from rpgkit.errors import RpgkitError
from rpgkit.motionlib import MotionState, schedulers
from rpgkit.robot import load_robot
from rpgkit.sim import as_tensor, make_sim
from rpgkit.tracking.frames import align_motion_state, anchor_offsets
from rpgkit.tracking.observations import ActorObsBuilder, CriticObsBuilder, RobotState, projected_gravity
from rpgkit.tracking.rotations import quat_rotate_inverse
from rpgkit.train import rewards as R
from rpgkit.train.config import TrainConfig
from rpgkit.train.rpg import rpg_episode_steps, skill_durations
from rpgkit.train.sampling import StartSampler, SwitchTimeSampler, TargetSampler

# Termination rules (``EnvConfig.termination``).
TERMINATIONS = ("curriculum", "relative")
CONTROL_DT = 0.02  # the paper's 50 Hz policy, which tracking_policy and the evaluator also assume
# The reward term names come from the term table (re-exported here for older imports).
REWARD_TERMS, PENALTY_TERMS = R.REWARD_TERMS, R.PENALTY_TERMS
# RobotState fields read from the sim (``last_actions`` is the env's own buffer).
_SIM_STATE_FIELDS = (
    "root_pos", "root_quat", "root_lin_vel", "root_ang_vel", "joint_pos", "joint_vel",
    "body_pos", "body_quat", "body_lin_vel", "body_ang_vel",
)


def training_library(lib, cfg: TrainConfig):
    """The clips as the trainers track them: ``lib`` grounded on the floor when ``cfg.env.ground_reference``.

    Experts and the gate over them must see the same reference (a clip floating 7 cm higher changes what
    the experts observe and every position reward), so both trainers prepare their clips here.
    """
    if not cfg.env.ground_reference:
        return lib
    from rpgkit.motionlib.ground import grounded_library

    return grounded_library(lib)


class TrackingEnv(VecEnv):
    """See module docstring. ``motion_lib`` is a ``rpgkit.motionlib.MotionLib`` on ``cfg.device``."""

    def __init__(self, motion_lib, cfg: TrainConfig) -> None:
        if motion_lib.robot != cfg.robot:
            raise RpgkitError(f"motion library is for {motion_lib.robot!r} but the config trains {cfg.robot!r}")
        self.cfg = cfg
        self.lib = motion_lib
        self.device = cfg.device
        ec = cfg.env
        if abs(ec.sim_dt * ec.decimation - CONTROL_DT) > 1e-9:
            raise RpgkitError(f"env.sim_dt {ec.sim_dt} s x env.decimation {ec.decimation} must be the "
                              f"{CONTROL_DT * 1000:.0f} ms control step (50 Hz), got {ec.sim_dt * ec.decimation:.6g} s")
        self.robot = load_robot(
            cfg.robot, gains=ec.gains, default_pose=ec.default_pose, self_collision=ec.self_collision,
            sim_dt=ec.sim_dt,
        )
        self.num_envs = N = cfg.num_envs
        self.num_actions = J = self.robot.num_joints
        self.sim = make_sim(
            cfg.sim_backend,
            self.robot,
            N,
            decimation=ec.decimation,
            num_threads=ec.num_threads,
            randomization=cfg.domain_rand,
            seed=cfg.seed,
            device=cfg.device,
        )
        self.dt = self.sim.control_dt
        self.gen = torch.Generator(device=self.device).manual_seed(cfg.seed)
        dev = self.device
        f32 = dict(dtype=torch.float32, device=dev)

        # Skills and their clips.
        self.skill_names = list(motion_lib.skill_names)
        self.num_skills = M = len(self.skill_names)
        self._skill_motions = [motion_lib.motion_ids_of_skill(s).to(dev) for s in self.skill_names]
        self._skill_of_motion = motion_lib.skill_index(torch.arange(motion_lib.num_motions, device=dev))
        durations = skill_durations(motion_lib.lengths.to(dev), self._skill_of_motion, M)
        self.skill_durations_s = durations
        self.rpg = cfg.rpg
        if self.rpg.enabled:
            self.max_episode_length = rpg_episode_steps(durations, self.dt)
        else:
            self.max_episode_length = int(torch.ceil(motion_lib.lengths.max() / self.dt).item()) + 1

        # Robot constants.
        r = self.robot
        self.default_q = torch.as_tensor(r.default_joint_pos, **f32)
        self.q_lower, self.q_upper = torch.as_tensor(r.joint_lower, **f32), torch.as_tensor(r.joint_upper, **f32)
        self.vel_limit = torch.as_tensor(r.velocity_limit, **f32)
        self.effort_limit = torch.as_tensor(r.effort_limit, **f32)
        names = list(r.tracked_point_names)
        self.upper_ids = torch.tensor([names.index(n) for n in R.UPPER_BODY_POINTS], device=dev)
        self.feet_ids = torch.tensor([names.index(n) for n in R.FEET_POINTS], device=dev)
        if ec.termination not in TERMINATIONS:
            raise RpgkitError(f"env.termination: unknown rule {ec.termination!r}; valid rules: {list(TERMINATIONS)}")
        for n in (ec.anchor_body, *ec.end_effectors):
            if n not in names:
                raise RpgkitError(f"env: unknown tracked point {n!r}; valid points: {names}")
        self.anchor_id = names.index(ec.anchor_body)
        self.ee_ids = torch.tensor([names.index(n) for n in ec.end_effectors], device=dev)
        self.check_ids = torch.tensor([self.anchor_id, *self.ee_ids.tolist()], device=dev)
        if ec.point_dist_limit is not None and not ec.point_dist_limit > 0:
            raise RpgkitError(f"env.point_dist_limit: must be > 0 [m] or null, got {ec.point_dist_limit}")
        self.sampler = StartSampler(motion_lib.lengths, cfg.sampling, truncate=self.dt, device=dev)
        rc = cfg.rpg
        self.target_sampler = TargetSampler(
            M, rc.target_sampling, rc.target_uniform_share, rc.target_ema, rc.target_floor, dev
        )
        self.switch_timer = SwitchTimeSampler(
            motion_lib.lengths, rc.p_trans, rc.switch_timing, rc.switch_timing_bin_s, rc.target_uniform_share,
            rc.target_ema, rc.target_floor, rc.switch_timing_max_scale, dev,
        )

        # Per-world bookkeeping.
        self.skill = torch.arange(N, device=dev) % M
        self.came_from = torch.full((N,), -1, dtype=torch.long, device=dev)  # source of the last transition
        self.holding = torch.zeros(N, dtype=torch.bool, device=dev)  # rpg.hold_target: no draw until the clip ends
        self.left_motion = torch.zeros(N, dtype=torch.long, device=dev)  # ... its clip and reference time [s]
        self.left_time = torch.zeros(N, **f32)
        # Control steps since the last transition (a large number after a reset: no grace window then).
        self.since_switch = torch.full((N,), 1 << 30, dtype=torch.long, device=dev)
        if not rc.switch_grace >= 0:
            raise RpgkitError(f"rpg.switch_grace: must be >= 0 [s], got {rc.switch_grace}")
        self.grace_steps = round(rc.switch_grace / self.dt)
        self.motion_id = torch.zeros(N, dtype=torch.long, device=dev)
        self.ref_time = torch.zeros(N, **f32)
        self.ref_yaw = torch.zeros(N, **f32)
        self.ref_shift = torch.zeros(N, 2, **f32)
        self.episode_length_buf = torch.zeros(N, dtype=torch.long, device=dev)
        self.actions = torch.zeros(N, J, **f32)
        self.last_actions = torch.zeros(N, J, **f32)
        self.air_time = torch.zeros(N, 2, **f32)
        self.last_contact = torch.zeros(N, 2, dtype=torch.bool, device=dev)
        self.next_push = torch.zeros(N, **f32)
        self.body_dist_limit = ec.body_dist_start
        self.penalty_scale = ec.penalty_scale_start if ec.penalty_curriculum else 1.0
        self.mean_episode_length = 0.0

        self.actor_obs = ActorObsBuilder(r, N, cfg.obs, dev, generator=self.gen)
        self.critic_obs = CriticObsBuilder(r, N, cfg.obs, dev)
        rc = cfg.rewards
        self.sigma = R.AdaptiveSigma(M, rc.sigma0, rc.sigma_alpha, rc.adaptive_sigma, dev)
        unknown = sorted(set(rc.weights) - set(REWARD_TERMS))
        if unknown:
            raise RpgkitError(f"rewards.weights: unknown terms {unknown}; valid terms: {list(REWARD_TERMS)}")
        # Terms with a weight, in the order the per-step sum adds them; the tracking terms are computed
        # even at weight 0 (their sigmas adapt and the runner logs them), other zero-weight terms are skipped.
        self.reward_terms = [k for k, w in rc.weights.items() if w != 0.0]
        self._tracking_rows = [R.TERMS_BY_NAME[k] for k in rc.sigma0]
        self._other_rows = [
            R.TERMS_BY_NAME[k] for k in self.reward_terms if R.TERMS_BY_NAME[k].group not in (R.TRACKING, R.TERMINATION)
        ]
        self._penalty = {k for k in self.reward_terms if R.TERMS_BY_NAME[k].group == R.PENALTY}
        self.reward_const = R.RewardConstants(
            self.q_lower, self.q_upper, self.vel_limit, self.effort_limit, self.upper_ids, self.feet_ids, rc
        )
        self.last_torque = torch.zeros(N, J, **f32)
        # Seconds spent per phase of ``step`` since the last ``pop_timing`` (benchmarks/train_throughput.py).
        self.timing: dict[str, float] = defaultdict(float)
        self.episode_sums = {k: torch.zeros(N, **f32) for k in self.reward_terms}
        self._privileged()
        self._reset(torch.arange(N, device=dev))
        self._obs = self._compute_obs(torch.arange(N, device=dev))

    # ------------------------------------------------------------------ VecEnv API
    def get_observations(self) -> TensorDict:
        return self._obs

    @property
    def obs_layout(self) -> dict[str, list[tuple[str, int]]]:
        return {"policy": self.actor_obs.layout, "critic": self.critic_obs.layout}

    def step(self, actions: torch.Tensor):
        ec, dev = self.cfg.env, self.device
        self.last_actions = self.actions
        self.actions = actions.detach().to(dev).clamp(-ec.action_clip, ec.action_clip)
        base = self._ref.joint_pos if ec.residual_actions else self.default_q
        targets = base + self.robot.action_scale * self.actions
        clock = time.perf_counter()
        self.sim.step(targets)  # torch crosses to the backend (numpy, or DLPack for mjx)
        clock = self._tick("physics", clock)
        self.episode_length_buf += 1
        self.since_switch += 1
        state = self.robot_state()  # the one conversion of this step (rows that reset are refreshed below)

        terminated = self._terminations(state)
        rew, terms = self._rewards(state, terminated)
        time_out = self.episode_length_buf >= self.max_episode_length
        failed = torch.nonzero(terminated).flatten()
        src = self.came_from[failed]
        after = src >= 0  # failed since a transition: the pair's failure
        self.target_sampler.record_failures(src[after], self.skill[failed[after]])
        if self.switch_timer.adaptive:
            self.switch_timer.record_failures(self.left_motion[failed[after]], self.left_time[failed[after]])
        if self.target_sampler.adaptive:  # ... and not the start bin's (TargetSampler's docstring)
            failed = failed[~after]
        self.sampler.record_failures(self.motion_id[failed], self.ref_time[failed])
        self.sampler.update()

        # Reference time: +1 step, or +k with probability p_jump.
        tracked_time = self.ref_time
        if self.rpg.enabled:
            k = schedulers.time_jump(self.num_envs, self.rpg.p_jump, self.rpg.max_jump, self.gen, dev)
        else:
            k = torch.ones(self.num_envs, dtype=torch.long, device=dev)
        self.ref_time = self.ref_time + k.float() * self.dt
        clip_end = self.ref_time > self.lib.lengths[self.motion_id] - 1e-4  # the clip's last frame was the target
        switched = torch.zeros(self.num_envs, dtype=torch.bool, device=dev)
        if self.rpg.enabled:
            p_trans = (self.switch_timer.probabilities(self.motion_id, tracked_time) if self.switch_timer.adaptive
                       else self.rpg.p_trans)  # adaptive: the failure-scaled rate of each world's clip and bin
            if self.rpg.hold_target:  # a held world's clip cannot be left by a draw: its rate is 0 until the end
                p_trans = torch.where(self.holding, 0.0, p_trans)
            drawn, new_skill = schedulers.transition(self.skill, self.num_skills, p_trans, self.gen)
            if self.target_sampler.adaptive:
                new_skill = self.skill.clone()
                ids = torch.nonzero(drawn | clip_end).flatten()
                new_skill[ids] = self.target_sampler.sample(self.skill[ids], self.gen)
            else:
                forced = clip_end & ~drawn  # a finished clip hands over to a random skill too
                if forced.any():
                    new_skill = torch.where(
                        forced, torch.randint(self.num_skills, new_skill.shape, generator=self.gen, device=dev),
                        new_skill,
                    )
            switched = (drawn | clip_end) & ~(terminated | time_out)
        else:
            time_out = time_out | clip_end
        dones = terminated | time_out

        self._update_curriculum(dones)
        extras = {
            "time_outs": time_out & ~terminated,
            "switched": switched,
            "terminated": terminated,
            "reward_terms": terms,
        }
        done_ids = torch.nonzero(dones).flatten()
        if len(done_ids):
            extras["episode"] = self._episode_log(done_ids)
        clock = self._tick("rewards_terminations", clock)
        sw_ids = torch.nonzero(switched).flatten()
        if len(sw_ids):
            self.target_sampler.record_transitions(self.skill[sw_ids], new_skill[sw_ids])
            self.came_from[sw_ids] = self.skill[sw_ids]
            self.left_motion[sw_ids], self.left_time[sw_ids] = self.motion_id[sw_ids], tracked_time[sw_ids]
            if self.switch_timer.adaptive:
                self.switch_timer.record_transitions(self.motion_id[sw_ids], tracked_time[sw_ids])
            self.since_switch[sw_ids] = 0
            if self.rpg.hold_target:
                self.holding[sw_ids] = ~clip_end[sw_ids]  # a drawn transition holds b; a clip's end hands over freely
            self._start_skill(sw_ids, new_skill[sw_ids], state, random_time=False)
        self.target_sampler.update()
        if self.switch_timer.adaptive:
            self.switch_timer.update()
        if len(done_ids):
            self._reset(done_ids)
        pushed = self._push()
        self._refresh_state(state, torch.cat([done_ids, pushed]) if len(pushed) else done_ids)
        clock = self._tick("resets", clock)
        self._obs = self._compute_obs(done_ids, state)
        self._tick("reference_observations", clock)
        return self._obs, rew, dones, extras

    def _tick(self, phase: str, since: float) -> float:
        now = time.perf_counter()
        self.timing[phase] += now - since
        return now

    def pop_timing(self) -> dict[str, float]:
        """Seconds per phase of ``step`` (physics, rewards_terminations, resets, reference_observations)
        since the last call."""
        out, self.timing = dict(self.timing), defaultdict(float)
        return out

    # ------------------------------------------------------------------ state
    def robot_state(self) -> RobotState:
        s = self.sim

        def t(x):
            return as_tensor(x, self.device)

        return RobotState(
            root_pos=t(s.root_pos),
            root_quat=t(s.root_quat),
            root_lin_vel=t(s.root_lin_vel),
            root_ang_vel=t(s.root_ang_vel),
            joint_pos=t(s.joint_pos),
            joint_vel=t(s.joint_vel),
            body_pos=t(s.body_pos),
            body_quat=t(s.body_quat),
            body_lin_vel=t(s.body_lin_vel),
            body_ang_vel=t(s.body_ang_vel),
            last_actions=self.actions,
        )

    def _refresh_state(self, state: RobotState, ids: torch.Tensor) -> None:
        """Re-read worlds ``ids`` (reset or pushed since ``state`` was taken) into ``state``, in place."""
        if len(ids) == 0:
            return
        s, rows = self.sim, ids.cpu().numpy()
        for name in _SIM_STATE_FIELDS:
            getattr(state, name)[ids] = as_tensor(getattr(s, name)[rows], self.device)

    def _reference(self):
        """``(ref, future)`` as ``rpgkit.tracking.frames.reference_frames`` gives them, from one query.

        The robot is at reference time ``ref_time``; the policy is shown the frame it must reach after this
        control step (``ref_time + dt``) and the two after that: one ``query_future`` at offsets 0, 1, 2 and
        one re-anchoring, split into the frame and its future (the same numbers as two queries)."""
        frames = self.lib.query_future(self.motion_id, self.ref_time + self.dt, steps=(0, 1, 2), dt=self.dt)
        frames = align_motion_state(frames, self.ref_yaw, self.ref_shift)
        ref = MotionState(**{f.name: getattr(frames, f.name)[:, 0].contiguous() for f in fields(frames)})
        future = MotionState(**{f.name: getattr(frames, f.name)[:, 1:].contiguous() for f in fields(frames)})
        return ref, future

    def _privileged(self) -> None:
        p = self.sim.params
        self.com_offset = torch.as_tensor(p.com_offset, dtype=torch.float32, device=self.device)
        self.mass_scale = torch.as_tensor(p.mass_scale, dtype=torch.float32, device=self.device)

    def _compute_obs(self, reset_ids: torch.Tensor, state: RobotState | None = None) -> TensorDict:
        self._ref, self._future = self._reference()
        state = state if state is not None else self.robot_state()
        phase = self._ref.phase
        if len(reset_ids):
            self.actor_obs.reset(reset_ids, state, phase)
            self.critic_obs.reset(reset_ids, state, phase)
        shared = self.actor_obs.reference(state, self._ref, self._future)  # noise-free: one copy for both
        actor = self.actor_obs(state, self._ref, self._future, phase, shared)
        critic = self.critic_obs(state, self._ref, self._future, phase, self.com_offset, self.mass_scale, shared)
        return TensorDict({"policy": actor, "critic": critic}, batch_size=[self.num_envs], device=self.device)

    # ------------------------------------------------------------------ rewards / terminations
    def _rewards(self, s: RobotState, terminated: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Per-step reward ``dt * sum_k w_k r_k`` over the term table's rows, and each term's value."""
        rc, sim, dev = self.cfg.rewards, self.sim, self.device
        tau = as_tensor(sim.joint_torque, dev)
        contact = as_tensor(sim.foot_contact, dev, dtype=None)
        contact_filt = contact | self.last_contact
        first_contact = (self.air_time > 0) & contact_filt
        self.air_time += self.dt
        ctx = R.RewardContext(
            state=s,
            ref=self._ref,
            const=self.reward_const,
            torque=tau,
            last_torque=self.last_torque,
            foot_force=as_tensor(sim.foot_force, dev),
            first_contact=first_contact,
            air_time=self.air_time,
            collision=as_tensor(sim.collision, dev),
            terminated=terminated,
        )
        terms = self.sigma(self.skill, {t.name: t.fn(ctx) for t in self._tracking_rows})
        terms.update({t.name: t.fn(ctx) for t in self._other_rows})
        self.air_time *= ~contact_filt
        self.last_contact = contact
        self.last_torque = tau
        total = torch.zeros(self.num_envs, device=dev)
        for k in self.reward_terms:
            if k == "termination":
                continue
            r = self.dt * rc.weights[k] * terms[k]
            if k in self._penalty:
                r = r * self.penalty_scale
            self.episode_sums[k] += r
            total += r
        if "termination" in self.episode_sums:  # added last, once the other terms are summed
            terms["termination"] = R.termination_term(ctx)
            r = self.dt * rc.weights["termination"] * terms["termination"]
            self.episode_sums["termination"] += r
            total = total + r
        return total, terms

    def _terminations(self, s: RobotState) -> torch.Tensor:
        out = self._tracking_terminations(s)
        if self.grace_steps > 0:  # just after a transition: only a fall counts (RPGConfig.switch_grace)
            grace = self.since_switch <= self.grace_steps
            if grace.any():
                ec = self.cfg.env
                tilt = torch.linalg.norm(projected_gravity(s.root_quat)[:, :2], dim=-1) > ec.tilt_limit
                fallen = tilt | (s.root_pos[:, 2] < ec.fall_height) | ~torch.isfinite(s.root_pos).all(-1)
                out = torch.where(grace, fallen, out)
        return out

    def _tracking_terminations(self, s: RobotState) -> torch.Tensor:
        ec, ref = self.cfg.env, self._ref
        bad = ~torch.isfinite(s.root_pos).all(-1)
        if ec.termination == "relative":
            a = self.anchor_id
            height = (s.body_pos[:, a, 2] - ref.body_pos[:, a, 2]).abs() > ec.anchor_height_limit
            g_err = projected_gravity(s.body_quat[:, a])[:, 2] - projected_gravity(ref.body_quat[:, a])[:, 2]
            ori = g_err.abs() > ec.anchor_ori_limit
            ee = (s.body_pos[:, self.ee_ids, 2] - ref.body_pos[:, self.ee_ids, 2]).abs().amax(-1)
            out = height | ori | (ee > ec.end_effector_height_limit) | bad
            if ec.point_dist_limit is not None:  # 3D, anchor and end effectors (the evaluator's points)
                pts = self.check_ids
                far = torch.linalg.norm(s.body_pos[:, pts] - ref.body_pos[:, pts], dim=-1).amax(-1)
                out = out | (far > ec.point_dist_limit)
            return out
        tilt = torch.linalg.norm(projected_gravity(s.root_quat)[:, :2], dim=-1) > ec.tilt_limit
        height = (s.root_pos[:, 2] - ref.root_pos[:, 2]).abs() > ec.height_limit
        far = torch.linalg.norm(s.body_pos - ref.body_pos, dim=-1).amax(-1) > self.body_dist_limit
        return tilt | height | far | bad

    def curriculum_state(self) -> dict:
        """The curricula's state (termination distance, penalty scale, their episode-length EMA, start-bin
        failure statistics, transition-pair failure statistics) to save."""
        return {
            "body_dist_limit": self.body_dist_limit,
            "penalty_scale": self.penalty_scale,
            "mean_episode_length": self.mean_episode_length,
            "start_sampler": self.sampler.state_dict(),
            "target_sampler": self.target_sampler.state_dict(),
            "switch_timer": self.switch_timer.state_dict(),
        }

    def load_curriculum_state(self, state: dict) -> None:
        """Continue the curricula from :meth:`curriculum_state` (``penalty_scale`` may be absent in old runs)."""
        self.body_dist_limit, self.mean_episode_length = state["body_dist_limit"], state["mean_episode_length"]
        self.penalty_scale = state.get("penalty_scale", self.penalty_scale)
        if "start_sampler" in state:
            self.sampler.load_state_dict(state["start_sampler"])
        if "target_sampler" in state:
            self.target_sampler.load_state_dict(state["target_sampler"])
        if "switch_timer" in state:
            self.switch_timer.load_state_dict(state["switch_timer"])

    def _update_curriculum(self, dones: torch.Tensor) -> None:
        ec = self.cfg.env
        if dones.any():
            lengths = self.episode_length_buf[dones].float().mean().item()
            self.mean_episode_length = 0.99 * self.mean_episode_length + 0.01 * lengths
        if self.mean_episode_length > ec.curriculum_up_len:
            self.body_dist_limit = max(ec.body_dist_min, self.body_dist_limit * (1 - ec.body_dist_degree))
            if ec.penalty_curriculum:
                self.penalty_scale = min(1.0, self.penalty_scale * (1 + ec.penalty_degree))
        elif self.mean_episode_length < ec.curriculum_down_len:
            self.body_dist_limit = min(ec.body_dist_start, self.body_dist_limit * (1 + ec.body_dist_degree))
            if ec.penalty_curriculum:
                self.penalty_scale = max(ec.penalty_scale_start, self.penalty_scale * (1 - ec.penalty_degree))

    def _episode_log(self, ids: torch.Tensor) -> dict[str, float]:
        log = {}
        for k, v in self.episode_sums.items():
            log[k] = v[ids].mean().item()
            v[ids] = 0.0
        log["length"] = self.episode_length_buf[ids].float().mean().item()
        return log

    # ------------------------------------------------------------------ resets and skill changes
    def _pick_motions(self, skills: torch.Tensor) -> torch.Tensor:
        out = torch.empty_like(skills)
        for m, ids in enumerate(self._skill_motions):
            sel = skills == m
            n = int(sel.sum())
            if n:
                out[sel] = ids[torch.randint(len(ids), (n,), generator=self.gen, device=self.device)]
        return out

    def _start_skill(self, ids: torch.Tensor, skills: torch.Tensor, state: RobotState, random_time: bool) -> None:
        """Point worlds ``ids`` at a clip of ``skills``; frame 0 re-anchored under the robot (transition)."""
        self.skill[ids] = skills
        self.motion_id[ids] = self._pick_motions(skills)
        if random_time:
            self.ref_time[ids] = self.sampler.sample(self.motion_id[ids], generator=self.gen)
            self.ref_yaw[ids] = 0.0
            self.ref_shift[ids] = 0.0
        else:
            self.ref_time[ids] = 0.0
            first = self.lib.query(self.motion_id[ids], self.ref_time[ids])
            yaw, shift = anchor_offsets(state.root_pos[ids], state.root_quat[ids], first.root_pos, first.root_quat)
            self.ref_yaw[ids], self.ref_shift[ids] = yaw, shift

    def _reset(self, ids: torch.Tensor) -> None:
        """Reference state initialization of worlds ``ids`` (new DR parameters, new skill under RPG)."""
        if self.rpg.enabled:
            skills = torch.randint(self.num_skills, ids.shape, generator=self.gen, device=self.device)
        else:
            skills = ids % self.num_skills
        self._start_skill(ids, skills, None, random_time=True)
        self.came_from[ids] = -1
        self.holding[ids] = False
        self.since_switch[ids] = 1 << 30
        ids_np = ids.cpu().numpy()
        self.sim.randomize(ids_np)
        self._privileged()
        s = self.lib.query(self.motion_id[ids], self.ref_time[ids])
        ang_body = quat_rotate_inverse(s.root_quat, s.root_ang_vel)
        root_pos = s.root_pos.clone()
        root_pos[:, 2] += 0.01  # avoid starting with the feet inside the floor
        joint_pos, root_vel = s.joint_pos, s.root_lin_vel
        ec = self.cfg.env
        if ec.reset_joint_noise > 0:  # small perturbations: the policy must recover, not replay
            u = 2 * torch.rand(joint_pos.shape, generator=self.gen, device=self.device) - 1
            joint_pos = torch.clamp(joint_pos + ec.reset_joint_noise * u, self.q_lower, self.q_upper)
        if ec.reset_root_vel_noise > 0:
            u = 2 * torch.rand(root_vel.shape, generator=self.gen, device=self.device) - 1
            root_vel = root_vel + ec.reset_root_vel_noise * u
        self.sim.set_state(
            ids_np,
            *(
                x.double().cpu().numpy()
                for x in (root_pos, s.root_quat, root_vel, ang_body, joint_pos, s.joint_vel)
            ),
        )
        self.episode_length_buf[ids] = 0
        self.actions[ids] = 0.0
        self.last_actions[ids] = 0.0
        self.air_time[ids] = 0.0
        self.last_torque[ids] = 0.0
        self.last_contact[ids] = False
        lo, hi = self.cfg.domain_rand.push_interval_s
        self.next_push[ids] = lo + (hi - lo) * torch.rand(len(ids), generator=self.gen, device=self.device)

    def _push(self) -> torch.Tensor:
        """Push the worlds whose push is due; returns their ids."""
        dr = self.cfg.domain_rand
        none = torch.zeros(0, dtype=torch.long, device=self.device)
        if not (self.cfg.env.push and dr.enabled and dr.push_max_lin_vel > 0):
            return none
        due = self.episode_length_buf.float() * self.dt >= self.next_push
        if not due.any():
            return none
        ids = torch.nonzero(due).flatten()
        v = torch.zeros(len(ids), 3)
        v[:, :2] = (2 * torch.rand(len(ids), 2, generator=self.gen, device=self.device) - 1) * dr.push_max_lin_vel
        self.sim.push(ids.cpu().numpy(), v.double().numpy())
        lo, hi = dr.push_interval_s
        self.next_push[ids] += lo + (hi - lo) * torch.rand(len(ids), generator=self.gen, device=self.device)
        return ids

    def close(self) -> None:
        self.sim.close()
