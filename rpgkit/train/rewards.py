"""Reward terms of the expert policies (paper Table "Rewards of Expert Policies", weights w^e).

Tracking terms have the form ``exp(-err / sigma)`` where ``err`` is a mean squared error (PBHC); the
``sigma`` of every tracking term adapts with PBHC's rule (:class:`AdaptiveSigma`). Penalties are plain
functions. Each function here is pure and batched: inputs (N, ...) tensors, output (N,).

Per-step reward = control_dt * sum_i w_i r_i (the legged_gym / HumanoidVerse convention), so a
weight is "per second". Notes where the paper's table is ambiguous:

* joint position / velocity / torque limits: the indicator of the table, counted over joints, against
  soft limits (PBHC: 0.95 of the position range and velocity limit, 0.85 of the effort limit);
* feet contact forces: ``sum_feet max(|F| - 400 N, 0)`` (PBHC; the table's ``min(., 0)`` is always 0);
* feet air time: the text says the term *encourages* long aerial phases, so it is
  ``sum_feet (T_air - 0.3 s)`` at touch-down with weight +1.0 (the table prints -1.0 next to it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from rpgkit.robot import g1
from rpgkit.tracking.rotations import quat_angle, quat_conj, quat_mul

# Names of the 27 tracked points grouped as the reward needs them (arms + hands + head; feet).
UPPER_BODY_POINTS = g1.UPPER_BODY_POINTS
FEET_POINTS = g1.FEET_BODY_NAMES

TRACKING_TERMS = (
    "joint_pos",
    "joint_vel",
    "body_pos",
    "body_rot",
    "body_vel",
    "body_ang_vel",
    "upper_body_pos",
    "feet_pos",
    "max_joint_pos",
)


@dataclass(frozen=True)
class RewardConfig:
    """Weights ``w^e`` and initial sigmas of the expert reward (units: see each term's function)."""

    weights: dict[str, float] = field(
        default_factory=lambda: {
            "joint_pos": 1.0,
            "joint_vel": 1.0,
            "body_pos": 2.0,
            "body_rot": 0.5,
            "body_vel": 0.5,
            "body_ang_vel": 0.5,
            "upper_body_pos": 4.0,
            "feet_pos": 1.0,
            "max_joint_pos": 1.0,
            "joint_pos_limits": -10.0,
            "joint_vel_limits": -5.0,
            "torque_limits": -5.0,
            "feet_contact_forces": -1e-2,
            "feet_air_time": 1.0,
            "feet_slip": -3.0,
            "torque": -1e-6,
            "torque_diff": 0.0,  # gating only (w^g -0.5): ||tau_t - tau_{t-1}||^2
            "collision": -30.0,
            "termination": -300.0,
            "alive": 0.8,
        }
    )
    # Initial sigma of each tracking term (PBHC main.yaml values; body_rot from ASAP, angle^2).
    sigma0: dict[str, float] = field(
        default_factory=lambda: {
            "joint_pos": 0.3,
            "joint_vel": 30.0,
            "body_pos": 0.015,
            "body_rot": 1.0,
            "body_vel": 1.0,
            "body_ang_vel": 15.0,
            "upper_body_pos": 0.015,
            "feet_pos": 0.01,
            "max_joint_pos": 1.0,
        }
    )
    adaptive_sigma: bool = True
    sigma_alpha: float = 1e-3
    soft_joint_pos_limit: float = 0.95
    soft_joint_vel_limit: float = 0.95
    soft_torque_limit: float = 0.85
    max_contact_force: float = 400.0  # N
    air_time_target: float = 0.3  # s
    slip_force_threshold: float = 1.0  # N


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
