"""Configuration of expert training: frozen dataclasses, loadable from YAML, stored with every run.

Defaults follow the paper where it gives a value and the anchors (ASAP/PBHC, anchors/training.md)
elsewhere. ``TrainConfig.from_yaml(path)`` accepts any subset of the nested fields, e.g.::

    num_envs: 128
    rpg: {p_trans: 0.005, p_jump: 0.01, max_jump: 5}
    ppo: {learning_rate: 5.0e-4}
    rewards: {weights: {alive: 1.0}}
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

from rpgkit.config_check import check_field, check_mapping, read_yaml_mapping
from rpgkit.errors import RpgkitError
from rpgkit.sim.randomization import DomainRandConfig
from rpgkit.tracking.observations import ObsConfig
from rpgkit.train.rewards import RewardConfig, gating_weights
from rpgkit.train.sampling import StartSamplingConfig


@dataclass(frozen=True)
class RPGConfig:
    """The paper's two randomizations (section III-C).

    Attributes:
        enabled: False = the ASAP-style baseline (independent single-skill experts, episode = one clip).
        p_trans: per-control-step probability of a policy transition (a new skill ~ U(M), its reference
            restarts at frame 0, its expert takes over from the current simulator state).
        p_jump: per-control-step probability that the reference jumps ahead by k ~ U{1..K} steps.
        max_jump: K [control steps].
        target_sampling: which skill a transition hands over to: ``uniform`` (the paper's U(M)) or
            ``adaptive`` (more often to the pairs whose transitions fail; ``rpgkit.train.sampling.TargetSampler``).
        target_uniform_share / target_ema / target_floor: the adaptive draw's uniform share, the weight
            of the newest control step in its moving averages, and the rate added to every pair.
        switch_grace: for this long after a transition [s] only a fall ends the episode (the root tilted
            past ``env.tilt_limit`` or the pelvis under ``env.fall_height``), not the tracking-error
            checks. The new reference's frame 0 can be far from the robot (a hand out of a punch, the
            pelvis in mid-jump): without a grace window such transitions end at their first step and their
            expert never practises the recovery that ``rpgkit eval`` asks for (its success rule starts
            0.5 s after a switch). 0 (the default) keeps every check from the first step.
        switch_timing: when transitions happen: ``uniform`` (the paper: ``p_trans`` at every step) or
            ``adaptive`` (``p_trans`` scaled up, at most ``switch_timing_max_scale`` times, in the
            ``switch_timing_bin_s`` bins of a clip whose transitions fail, down elsewhere; the clip's mean
            rate stays ``p_trans``; it shares ``target_uniform_share``, ``target_ema`` and ``target_floor``;
            ``rpgkit.train.sampling.SwitchTimeSampler``).
        hold_target: a world that a drawn transition (not a clip's end) switched keeps its new skill until
            that clip ends, as in the evaluator's Table II trial (a left mid-clip, b played to its end);
            the clip after it can be left at any time again. False (the paper) draws at every step.
    """

    enabled: bool = True
    p_trans: float = 0.005  # mean 200 steps = 4 s between transitions, about one clip
    p_jump: float = 0.01
    max_jump: int = 5
    target_sampling: str = "uniform"
    target_uniform_share: float = 0.3
    target_ema: float = 0.002  # a horizon of ~500 control steps, like the start-bin sampler's
    target_floor: float = 0.02
    switch_grace: float = 0.0
    switch_timing: str = "uniform"
    switch_timing_bin_s: float = 0.5
    switch_timing_max_scale: float = 4.0
    hold_target: bool = False


@dataclass(frozen=True)
class EnvConfig:
    """The tracking env (units: s, m, rad).

    Attributes:
        gains / default_pose: ``rpgkit.robot`` presets; self_collision adds the capsules the collision
            penalty needs.
        sim_dt / decimation: the physics step [s] and physics steps per control step; their product must
            be the paper's 20 ms control step (5 ms x 4, the default; 2.5 ms x 8 doubles the physics cost
            and did not raise the 1 kHz evaluator's Table II: docs/training.md, "Phase 10").
            ``domain_rand.ctrl_delay_substeps`` counts physics steps of ``sim_dt``.
        num_threads: simulation threads (None: all cores).
        tilt_limit: terminate when |projected gravity xy| exceeds it (PBHC 0.75).
        fall_height: a pelvis under this height [m] has fallen (the evaluator's ``fall_height``); checked
            inside a transition's grace window (``rpg.switch_grace``), where the tracking checks are off.
        height_limit: terminate when |root z - reference root z| exceeds it [m].
        body_dist_*: the "motion far" termination on any of the 27 points; the threshold starts at
            ``body_dist_start`` and moves towards ``body_dist_min`` by a factor ``1 -+ body_dist_degree``
            per step when the mean episode length is above ``curriculum_up_len`` (below ``curriculum_down_len``
            it relaxes towards ``body_dist_start``) [control steps].
        action_clip: actions are clipped to +-this before scaling (ASAP 100).
        residual_actions: False (paper): q* = q_default + 0.25 a; True: q* = q_ref + 0.25 a.
        push: apply DR pushes (interval and size in ``domain_rand``).
        penalty_curriculum: scale the penalty terms (``PENALTY_TERMS``: limits, contact force, slip,
            torque, collision; not termination) by a factor that starts at ``penalty_scale_start`` and
            grows by ``1 + penalty_degree`` per step while the mean episode length is above
            ``curriculum_up_len`` (ASAP/PBHC's reward-penalty curriculum; the paper is silent on it,
            but with full-size penalties a fresh policy earns mostly penalties).
        termination: ``curriculum`` (tilt, root height and the body-distance curriculum above) or
            ``relative`` (BeyondMimic-style, against the reference: the anchor body's height error over
            ``anchor_height_limit`` [m], its gravity-direction error (z of the projected gravity) over
            ``anchor_ori_limit``, or any end effector's height error over ``end_effector_height_limit`` [m]);
            with ``point_dist_limit`` [m] also when the anchor or an end effector is that far from its
            reference in 3D (the points and frame of the evaluator's success rule, which the height-only
            checks leave open: a foot or hand may drift sideways without limit).
        anchor_body / end_effectors: tracked-point names those checks use.
        reset_joint_noise: uniform noise on the joint angles of a reset world [rad] (reset perturbation).
        reset_root_vel_noise: uniform noise on the root's linear velocity of a reset world [m/s].
        ground_reference: shift each clip vertically so its supporting foot stands on the floor of the
            simulated G1 (``rpgkit.motionlib.ground``; done by ``train_experts``).
    """

    gains: str = "pbhc"
    default_pose: str = "pbhc"
    self_collision: bool = True
    sim_dt: float = 0.005
    decimation: int = 4
    num_threads: int | None = None
    tilt_limit: float = 0.75
    height_limit: float = 0.3
    fall_height: float = 0.35
    body_dist_start: float = 1.5
    body_dist_min: float = 0.3
    body_dist_degree: float = 2.5e-5
    curriculum_up_len: float = 42.0
    curriculum_down_len: float = 40.0
    action_clip: float = 100.0
    residual_actions: bool = False
    push: bool = True
    penalty_curriculum: bool = True
    penalty_scale_start: float = 0.1
    penalty_degree: float = 1e-4
    ground_reference: bool = True
    termination: str = "curriculum"
    anchor_body: str = "torso_link"
    end_effectors: tuple[str, ...] = (
        "left_ankle_roll_link", "right_ankle_roll_link", "left_hand_link", "right_hand_link"
    )
    anchor_height_limit: float = 0.25
    anchor_ori_limit: float = 0.8
    end_effector_height_limit: float = 0.25
    point_dist_limit: float | None = None
    reset_joint_noise: float = 0.0
    reset_root_vel_noise: float = 0.0


@dataclass(frozen=True)
class PPOConfig:
    """PPO and network settings (ASAP/PBHC ``ppo.yaml``; rsl-rl-lib 5.5.1 ``PPO`` arguments), plus how the
    update runs (``overlap``, ``fused_adam``, ``mixed_precision``: speed, not the algorithm)."""

    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    init_noise_std: float = 0.8
    obs_normalization: bool = True
    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.01
    learning_rate: float = 1e-3
    max_grad_norm: float = 1.0
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    # A fixed learning rate for the critic (its own Adam group, rpgkit.train.optim); None: the critic shares
    # the actor's rate, which the adaptive schedule sets from the actor's KL (rsl-rl's behaviour).
    critic_learning_rate: float | None = None
    # Collect the next rollout while the experts learn from the last one (two cores busy at once; a
    # one-iteration policy lag; not bitwise reproducible, since both threads draw from torch's RNG).
    overlap: bool = False
    # With overlap, PPO's ratio against the policy that collected the samples ("behaviour", exact importance
    # ratio) or against the policy at the start of the update ("start": the ratio starts at 1; train/overlap.py).
    overlap_ratio: str = "behaviour"
    # Adam with the fused (single-kernel) step.
    fused_adam: bool = True
    # bf16 autocast of the PPO update's forward passes (rsl-rl's use_mixed_precision) with the action-mean and
    # value heads kept in float32 (rpgkit.train.precision); pays off only on
    # CPUs with AMX / AVX512-BF16 (benchmarks/train_throughput.py measures it).
    mixed_precision: bool = False


@dataclass(frozen=True)
class TrainConfig:
    """Everything a run needs besides the motions."""

    robot: str = "g1_23dof"
    num_envs: int = 64
    iterations: int = 1000
    seed: int = 0
    device: str = "cpu"
    # Physics backend (``rpgkit.sim.SIM_BACKENDS``): "cpu" = MuJoCo on a thread pool, "mjx" = MJX on the
    # JAX device matching ``device`` (needs the [mjx] extra; state reaches torch through DLPack).
    sim_backend: str = "cpu"
    save_interval: int = 50
    torch_threads: int = 1
    # Expert checkpoint whose actor (weights + observation normalizer) starts every expert, or an expert
    # run folder whose experts/<skill>/ start the experts of the same skill; the action noise restarts at
    # ppo.init_noise_std and the critics start fresh. A balancing policy (e.g. datasets/policies/stand.pt)
    # spares a small CPU run the ~1 M steps of learning not to fall.
    init_from: str | None = None
    # Per-skill sources that override init_from for those skills ({kick: runs/abl_kick_asap}): an expert
    # checkpoint, or a run folder whose expert of that skill starts this run's (e.g. a single-clip ablation
    # grafted into a multi-skill run).
    init_from_skills: dict[str, str] | None = None
    # After init_from: regress the actors so that this joint group ("upper": arms, "all") aims at the
    # reference (rpgkit.train.warmstart; the paper's action space, a learned feed-forward). None: off.
    feedforward_init: str | None = None
    env: EnvConfig = field(default_factory=EnvConfig)
    rpg: RPGConfig = field(default_factory=RPGConfig)
    sampling: StartSamplingConfig = field(default_factory=StartSamplingConfig)
    obs: ObsConfig = field(default_factory=ObsConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    domain_rand: DomainRandConfig = field(default_factory=DomainRandConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)

    def to_dict(self) -> dict:
        return _to_plain(dataclasses.asdict(self))

    @staticmethod
    def from_dict(d: dict, where: str = "config") -> TrainConfig:
        return _from_dict(TrainConfig, d, where)

    @staticmethod
    def from_yaml(path: str | Path) -> TrainConfig:
        return TrainConfig.from_dict(_read_yaml(path, "training config"), str(path))

    def replace(self, **changes) -> TrainConfig:
        return dataclasses.replace(self, **changes)


# The gate's PPO: the experts' settings except the exploration noise (on the 2N logits), no entropy bonus,
# a smaller learning rate, and the light gate MLP as the actor.
GATING_PPO = PPOConfig(actor_hidden_dims=(256, 128), init_noise_std=0.5, entropy_coef=0.0, learning_rate=3e-4)


@dataclass(frozen=True)
class GatingConfig:
    """Gating training settings (``rpgkit train gating``).

    Attributes:
        num_envs, iterations, seed, device, save_interval, torch_threads: as ``TrainConfig``.
        smooth_coef: temporal smoothness regularizer on the weights (loss coefficient; the paper gives none).
        task_reward_weight: weight of the task-ID term (paper w^g 2.0), per second like the others.
        ppo: rsl-rl PPO settings of the gate (:data:`GATING_PPO`): ``actor_hidden_dims`` are the gate MLP's
            widths, ``init_noise_std`` the initial std of the exploration noise on the gate's logits (PPO's
            action is the 2N logits; the executed weights are their per-half softmax, so the robot only
            ever sees blends of expert actions, never joint-space noise); ``overlap`` / ``fused_adam`` as
            for the experts.
        rewards: the gating env's reward (weights: the paper's w^g column of the term table).
        physics_threads: simulation threads of the gating env; ``None`` keeps the expert run's
            ``env.num_threads``. With ``ppo.overlap`` on two cores, 1 leaves the other core to the update.
    """

    num_envs: int = 64
    iterations: int = 200
    seed: int = 0
    device: str = "cpu"
    save_interval: int = 25
    torch_threads: int = 1
    smooth_coef: float = 0.1
    task_reward_weight: float = 2.0
    ppo: PPOConfig = field(default_factory=lambda: GATING_PPO)
    rewards: RewardConfig = field(default_factory=lambda: RewardConfig(weights=gating_weights()))
    physics_threads: int | None = None

    def to_dict(self) -> dict:
        return _to_plain(dataclasses.asdict(self))

    @staticmethod
    def from_dict(d: dict, where: str = "gating config") -> GatingConfig:
        return _from_dict(GatingConfig, nest_flat_gating_fields(d), where)

    @staticmethod
    def from_yaml(path: str | Path) -> GatingConfig:
        return GatingConfig.from_dict(_read_yaml(path, "gating config"), str(path))

    def replace(self, **changes) -> GatingConfig:
        return dataclasses.replace(self, **changes)


# Fields the first GatingConfig kept flat (run folders written before it nested PPOConfig / RewardConfig).
_FLAT_GATING_PPO_FIELDS = (
    "critic_hidden_dims", "init_noise_std", "num_steps_per_env", "num_learning_epochs", "num_mini_batches",
    "clip_param", "gamma", "lam", "value_loss_coef", "entropy_coef", "learning_rate", "max_grad_norm", "desired_kl",
)


def nest_flat_gating_fields(d: dict) -> dict:
    """Map an old, flat gating config (``runs/rpg_gate_stand/config.yaml``) onto the nested fields:
    the PPO fields into ``ppo``, ``gate_hidden_dims`` to ``ppo.actor_hidden_dims``, ``reward_weights`` to
    ``rewards.weights``. A nested mapping is returned unchanged; nested values win over flat ones."""
    flat = {k: d[k] for k in (*_FLAT_GATING_PPO_FIELDS, "gate_hidden_dims", "reward_weights") if k in d}
    if not flat:
        return d
    out = {k: v for k, v in d.items() if k not in flat}
    ppo = {k: v for k, v in flat.items() if k in _FLAT_GATING_PPO_FIELDS}
    if "gate_hidden_dims" in flat:
        ppo["actor_hidden_dims"] = flat["gate_hidden_dims"]
    out["ppo"] = {**ppo, **(d.get("ppo") or {})}
    if "reward_weights" in flat:
        rewards = dict(d.get("rewards") or {})
        rewards["weights"] = {**flat["reward_weights"], **rewards.get("weights", {})}
        out["rewards"] = rewards
    return out


def _read_yaml(path: str | Path, what: str) -> dict:
    path = Path(path)
    if not path.is_file():
        raise RpgkitError(f"config file {path} not found")
    return read_yaml_mapping(path, what)


def _to_plain(x):
    if isinstance(x, dict):
        return {k: _to_plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_plain(v) for v in x]
    return x


def _from_dict(cls, data: dict, where: str, base=None):
    """Build dataclass ``cls`` from a (partial) mapping; unknown keys are an error listing valid ones, and
    every value is checked against its field's type hint and range (``rpgkit.config_check``).

    Fields the mapping leaves out keep their value in ``base`` (default ``cls()``), nested configs included,
    so a config whose nested defaults differ from the nested class's own (``GatingConfig.ppo``) loads right.
    """
    check_mapping(where, cls, data)
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    base = cls() if base is None else base
    kwargs = {}
    for key, value in data.items():
        if key not in names:
            raise RpgkitError(f"{where}: unknown field {key!r} in {cls.__name__}; valid fields: {sorted(names)}")
        hint = hints[key]
        default = getattr(base, key)
        if dataclasses.is_dataclass(hint):
            kwargs[key] = _from_dict(hint, value, f"{where}.{key}", default)
        elif isinstance(default, dict) and isinstance(value, dict):
            unknown = set(value) - set(default)
            if unknown:
                raise RpgkitError(f"{where}.{key}: unknown names {sorted(unknown)}; valid names: {sorted(default)}")
            kwargs[key] = {**default, **check_field(where, key, hint, value)}
        else:
            kwargs[key] = check_field(where, key, hint, value)  # type (from the hint) and range
    return dataclasses.replace(base, **kwargs)
