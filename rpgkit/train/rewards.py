"""Reward terms of the experts and the gate: one table (paper Table "Rewards of Expert Policies", w^e and w^g).

:data:`REWARD_TABLE` has one row per term: name, function, group (tracking / penalty / bonus /
termination), expert weight ``w^e``, gating weight ``w^g`` and, for tracking terms, the initial sigma.
The name lists (:data:`TRACKING_TERMS`, :data:`PENALTY_TERMS`, :data:`REWARD_TERMS`), the default
``RewardConfig`` weights and sigmas, :data:`GATING_REWARD_WEIGHTS` and the logs all come from it, so
adding a term is one function and one row. Term functions are pure and batched, mjlab style: they take a
:class:`RewardContext` (robot state, reference, constants, sim torques and contacts) and return (N,).

Tracking terms have the form ``exp(-err / sigma)`` where ``err`` is a mean squared error (PBHC); the
``sigma`` of every tracking term adapts with PBHC's rule (:class:`AdaptiveSigma`). The tensor-level
helpers below (``err_*``, the penalties) take (N, ...) tensors and return (N,).

Per-step reward = control_dt * sum_i w_i r_i (the legged_gym / HumanoidVerse convention), so a
weight is "per second". Notes where the paper's table is ambiguous:

* joint position / velocity / torque limits: the indicator of the table, counted over joints, against
  soft limits (PBHC: 0.95 of the position range and velocity limit, 0.85 of the effort limit);
* feet contact forces: ``sum_feet max(|F| - 400 N, 0)`` (PBHC; the table's ``min(., 0)`` is always 0);
* feet air time: the text says the term *encourages* long aerial phases, so it is
  ``sum_feet (T_air - 0.3 s)`` at touch-down with weight +1.0 (the table prints -1.0 next to it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import torch

from rpgkit.robot import g1
from rpgkit.tracking.rotations import quat_angle, quat_conj, quat_mul

# Names of the 27 tracked points grouped as the reward needs them (arms + hands + head; feet).
UPPER_BODY_POINTS = g1.UPPER_BODY_POINTS
FEET_POINTS = g1.FEET_BODY_NAMES

# --- tracking errors (mean squared, what enters exp(-err / sigma)) -----------------------------


def err_joint_pos(q, q_ref):
    return ((q - q_ref) ** 2).mean(-1)


def err_joint_vel(qd, qd_ref):
    return ((qd - qd_ref) ** 2).mean(-1)


def err_body_pos(p, p_ref):
    """Mean over points of the squared distance [m^2]; p (N, B, 3)."""
    return ((p - p_ref) ** 2).sum(-1).mean(-1)


def err_body_rot(quat, quat_ref):
    """Mean over points of the squared rotation angle between robot and reference [rad^2]."""
    return quat_angle(quat_mul(quat_ref, quat_conj(quat))).pow(2).mean(-1)


def err_max_joint_pos(q, q_ref):
    """Largest absolute joint error [rad] (the exp(-||.||_inf / sigma) term)."""
    return (q - q_ref).abs().amax(-1)


# --- penalties -----------------------------------------------------------------------------------


def joint_pos_limits(q, lower, upper, soft: float):
    mid, half = (upper + lower) / 2, (upper - lower) / 2 * soft
    return ((q < mid - half) | (q > mid + half)).float().sum(-1)


def joint_vel_limits(qd, vel_limit, soft: float):
    return (qd.abs() > vel_limit * soft).float().sum(-1)


def torque_limits(tau, effort_limit, soft: float):
    return (tau.abs() >= effort_limit * soft).float().sum(-1)


def feet_contact_forces(foot_force, max_force: float):
    """foot_force (N, 2, 3) [N]."""
    return (torch.linalg.norm(foot_force, dim=-1) - max_force).clamp(min=0).sum(-1)


def feet_air_time(first_contact, air_time, target: float):
    """At touch-down (first_contact (N,2) bool) the air time just ended minus ``target`` [s]."""
    return ((air_time - target) * first_contact.float()).sum(-1)


def feet_slip(foot_vel, foot_force, force_threshold: float):
    """Squared foot speed while the foot is loaded; foot_vel (N, 2, 3)."""
    loaded = torch.linalg.norm(foot_force, dim=-1) > force_threshold
    return ((foot_vel**2).sum(-1) * loaded.float()).sum(-1)


def torque_l2(tau):
    return (tau**2).sum(-1)


# --- the term table --------------------------------------------------------------------------------

TRACKING, PENALTY, BONUS, TERMINATION = "tracking", "penalty", "bonus", "termination"


@dataclass(frozen=True, eq=False)
class RewardConstants:
    """What the terms read from the robot and the env config; fixed for a run. Limits (J,) in policy joint
    order; ``upper_ids`` / ``feet_ids`` index the 27 tracked points."""

    q_lower: torch.Tensor
    q_upper: torch.Tensor
    vel_limit: torch.Tensor
    effort_limit: torch.Tensor
    upper_ids: torch.Tensor
    feet_ids: torch.Tensor
    cfg: RewardConfig


@dataclass(eq=False)
class RewardContext:
    """One control step's inputs to every term, batched over N worlds.

    ``state`` the measured robot (``rpgkit.tracking.RobotState``), ``ref`` the reference frame it was asked
    to reach (``MotionState``), ``torque`` / ``last_torque`` (N, J) [N m], ``foot_force`` (N, 2, 3) [N],
    ``first_contact`` (N, 2) touch-downs of this step, ``air_time`` (N, 2) [s] including this step,
    ``collision`` (N,) self/ground contact of a penalised body, ``terminated`` (N,) bool.
    Intermediates several terms share are computed once, on first use.
    """

    state: object
    ref: object
    const: RewardConstants
    torque: torch.Tensor
    last_torque: torch.Tensor
    foot_force: torch.Tensor
    first_contact: torch.Tensor
    air_time: torch.Tensor
    collision: torch.Tensor
    terminated: torch.Tensor

    @cached_property
    def body_pos_sq_dist(self) -> torch.Tensor:
        """(N, 27) squared distance of every tracked point to its reference [m^2] (body, upper body, feet)."""
        return ((self.state.body_pos - self.ref.body_pos) ** 2).sum(-1)


def joint_pos_term(c: RewardContext) -> torch.Tensor:
    return err_joint_pos(c.state.joint_pos, c.ref.joint_pos)


def joint_vel_term(c: RewardContext) -> torch.Tensor:
    return err_joint_vel(c.state.joint_vel, c.ref.joint_vel)


def body_pos_term(c: RewardContext) -> torch.Tensor:
    return c.body_pos_sq_dist.mean(-1)


def body_rot_term(c: RewardContext) -> torch.Tensor:
    return err_body_rot(c.state.body_quat, c.ref.body_quat)


def body_vel_term(c: RewardContext) -> torch.Tensor:
    return err_body_pos(c.state.body_lin_vel, c.ref.body_lin_vel)


def body_ang_vel_term(c: RewardContext) -> torch.Tensor:
    return err_body_pos(c.state.body_ang_vel, c.ref.body_ang_vel)


def upper_body_pos_term(c: RewardContext) -> torch.Tensor:
    return c.body_pos_sq_dist[:, c.const.upper_ids].mean(-1)


def feet_pos_term(c: RewardContext) -> torch.Tensor:
    return c.body_pos_sq_dist[:, c.const.feet_ids].mean(-1)


def max_joint_pos_term(c: RewardContext) -> torch.Tensor:
    return err_max_joint_pos(c.state.joint_pos, c.ref.joint_pos)


def joint_pos_limits_term(c: RewardContext) -> torch.Tensor:
    k = c.const
    return joint_pos_limits(c.state.joint_pos, k.q_lower, k.q_upper, k.cfg.soft_joint_pos_limit)


def joint_vel_limits_term(c: RewardContext) -> torch.Tensor:
    return joint_vel_limits(c.state.joint_vel, c.const.vel_limit, c.const.cfg.soft_joint_vel_limit)


def torque_limits_term(c: RewardContext) -> torch.Tensor:
    return torque_limits(c.torque, c.const.effort_limit, c.const.cfg.soft_torque_limit)


def feet_contact_forces_term(c: RewardContext) -> torch.Tensor:
    return feet_contact_forces(c.foot_force, c.const.cfg.max_contact_force)


def feet_air_time_term(c: RewardContext) -> torch.Tensor:
    return feet_air_time(c.first_contact, c.air_time, c.const.cfg.air_time_target)


def feet_slip_term(c: RewardContext) -> torch.Tensor:
    return feet_slip(c.state.body_lin_vel[:, c.const.feet_ids], c.foot_force, c.const.cfg.slip_force_threshold)


def torque_term(c: RewardContext) -> torch.Tensor:
    return torque_l2(c.torque)


def torque_diff_term(c: RewardContext) -> torch.Tensor:
    return torque_l2(c.torque - c.last_torque)


def collision_term(c: RewardContext) -> torch.Tensor:
    return c.collision


def termination_term(c: RewardContext) -> torch.Tensor:
    return c.terminated.float()


def alive_term(c: RewardContext) -> torch.Tensor:
    return torch.ones_like(c.collision)


@dataclass(frozen=True)
class RewardTerm:
    """One row of :data:`REWARD_TABLE`.

    Attributes:
        name: the key of ``RewardConfig.weights`` and of the logs.
        fn: ``fn(RewardContext) -> (N,)``; for a tracking term the error that enters ``exp(-err / sigma)``.
        group: ``tracking`` (exp kernel, adaptive sigma), ``penalty`` (scaled by the penalty curriculum),
            ``bonus`` or ``termination`` (added once the terminations are known).
        expert_weight / gating_weight: the paper's ``w^e`` and ``w^g`` [per second].
        sigma0: initial sigma of a tracking term (PBHC main.yaml; body_rot from ASAP, angle^2).
    """

    name: str
    fn: Callable[[RewardContext], torch.Tensor]
    group: str
    expert_weight: float
    gating_weight: float
    sigma0: float | None = None


# The paper's table "Rewards of Expert Policies" (w^e) and the gating column (w^g). Adding a term: write
# its function above and add a row here. The row order is the order the per-step sum adds the terms in.
REWARD_TABLE: tuple[RewardTerm, ...] = (
    RewardTerm("joint_pos", joint_pos_term, TRACKING, 1.0, 0.3, sigma0=0.3),
    RewardTerm("joint_vel", joint_vel_term, TRACKING, 1.0, 0.3, sigma0=30.0),
    RewardTerm("body_pos", body_pos_term, TRACKING, 2.0, 0.6, sigma0=0.015),
    RewardTerm("body_rot", body_rot_term, TRACKING, 0.5, 0.2, sigma0=1.0),
    RewardTerm("body_vel", body_vel_term, TRACKING, 0.5, 0.2, sigma0=1.0),
    RewardTerm("body_ang_vel", body_ang_vel_term, TRACKING, 0.5, 0.1, sigma0=15.0),
    RewardTerm("upper_body_pos", upper_body_pos_term, TRACKING, 4.0, 0.2, sigma0=0.015),
    RewardTerm("feet_pos", feet_pos_term, TRACKING, 1.0, 0.6, sigma0=0.01),
    RewardTerm("max_joint_pos", max_joint_pos_term, TRACKING, 1.0, 1.0, sigma0=1.0),
    RewardTerm("joint_pos_limits", joint_pos_limits_term, PENALTY, -10.0, -5.0),
    RewardTerm("joint_vel_limits", joint_vel_limits_term, PENALTY, -5.0, -3.0),
    RewardTerm("torque_limits", torque_limits_term, PENALTY, -5.0, -4.0),
    RewardTerm("feet_contact_forces", feet_contact_forces_term, PENALTY, -1e-2, -1e-2),
    RewardTerm("feet_air_time", feet_air_time_term, BONUS, 1.0, 1.0),
    RewardTerm("feet_slip", feet_slip_term, PENALTY, -3.0, -2.0),
    RewardTerm("torque", torque_term, PENALTY, -1e-6, -1e-6),
    RewardTerm("torque_diff", torque_diff_term, PENALTY, 0.0, -0.5),  # ||tau_t - tau_{t-1}||^2, gating only
    RewardTerm("collision", collision_term, PENALTY, -30.0, -20.0),
    RewardTerm("termination", termination_term, TERMINATION, -300.0, -300.0),
    RewardTerm("alive", alive_term, BONUS, 0.8, 0.8),
)
TERMS_BY_NAME: dict[str, RewardTerm] = {t.name: t for t in REWARD_TABLE}
# Every term the env computes (the keys ``RewardConfig.weights`` may use).
REWARD_TERMS: tuple[str, ...] = tuple(TERMS_BY_NAME)
TRACKING_TERMS: tuple[str, ...] = tuple(t.name for t in REWARD_TABLE if t.group == TRACKING)
# Terms the penalty curriculum scales (negative weights other than the termination penalty).
PENALTY_TERMS: tuple[str, ...] = tuple(t.name for t in REWARD_TABLE if t.group == PENALTY)
# The gating reward w^g. feet_air_time keeps the env's sign convention (a reward for long aerial phases).
GATING_REWARD_WEIGHTS: dict[str, float] = {t.name: t.gating_weight for t in REWARD_TABLE}


def tracking_rows() -> tuple[RewardTerm, ...]:
    return tuple(t for t in REWARD_TABLE if t.group == TRACKING)


def expert_weights() -> dict[str, float]:
    """The paper's ``w^e`` column (the default ``RewardConfig.weights``)."""
    return {t.name: t.expert_weight for t in REWARD_TABLE}


def gating_weights() -> dict[str, float]:
    """The paper's ``w^g`` column (the gate's default ``RewardConfig.weights``)."""
    return dict(GATING_REWARD_WEIGHTS)


@dataclass(frozen=True)
class RewardConfig:
    """Weights ``w^e`` and initial sigmas of the expert reward (units: see each term's function).

    The defaults come from :data:`REWARD_TABLE` (column ``expert_weight`` and the tracking rows' ``sigma0``).
    """

    weights: dict[str, float] = field(default_factory=expert_weights)
    # Initial sigma of each tracking term (PBHC main.yaml values; body_rot from ASAP, angle^2).
    sigma0: dict[str, float] = field(default_factory=lambda: {t.name: t.sigma0 for t in tracking_rows()})
    adaptive_sigma: bool = True
    sigma_alpha: float = 1e-3
    soft_joint_pos_limit: float = 0.95
    soft_joint_vel_limit: float = 0.95
    soft_torque_limit: float = 0.85
    max_contact_force: float = 400.0  # N
    air_time_target: float = 0.3  # s
    slip_force_threshold: float = 1.0  # N


class AdaptiveSigma:
    """PBHC's adaptive tracking sigma, one value per (skill, term).

    Every evaluation: ``ema <- (1 - alpha) ema + alpha * mean_err`` over the envs of that skill, then
    ``sigma <- min(ema, sigma)`` (sigma never grows). ``ema`` starts at ``sigma0``.
    """

    def __init__(
        self, num_skills: int, sigma0: dict[str, float], alpha: float, enabled: bool = True, device: str = "cpu"
    ) -> None:
        self.terms = tuple(sigma0)
        s0 = torch.tensor([sigma0[t] for t in self.terms], device=device)
        self.sigma = s0.repeat(num_skills, 1)  # (M, T)
        self.ema = self.sigma.clone()
        self.alpha, self.enabled = alpha, enabled

    def __call__(self, skill: torch.Tensor, errors: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Rewards exp(-err / sigma[skill]) per term (N,), after updating sigma with this batch."""
        err = torch.stack([errors[t] for t in self.terms], dim=-1)  # (N, T)
        if self.enabled:
            M = self.sigma.shape[0]
            sums = torch.zeros_like(self.sigma).index_add_(0, skill, err)
            counts = torch.zeros(M, device=err.device).index_add_(0, skill, torch.ones_like(skill, dtype=err.dtype))
            seen = counts > 0
            mean = sums[seen] / counts[seen, None]
            self.ema[seen] = (1 - self.alpha) * self.ema[seen] + self.alpha * mean
            self.sigma[seen] = torch.minimum(self.ema[seen], self.sigma[seen])
        r = torch.exp(-err / self.sigma[skill].clamp(min=1e-8))
        return {t: r[:, i] for i, t in enumerate(self.terms)}

    def state_dict(self) -> dict:
        return {"terms": list(self.terms), "sigma": self.sigma.clone(), "ema": self.ema.clone()}

    def load_state_dict(self, d: dict) -> None:
        self.sigma.copy_(d["sigma"])
        self.ema.copy_(d["ema"])
