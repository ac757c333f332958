"""``--perturb``: the robustness preset of the evaluator, one seeded draw of disturbances per trial.

Beyond the paper (which evaluates without disturbances). Each perturbed trial gets, from its own seed:

- observation noise at the training level (``Sim2SimConfig.obs_noise`` = 1: HumanoidVerse's actor
  noise, the level ASAP's experts and rpgkit's were trained with);
- a control delay of 20 ms (one control step is 20 ms: the target of step t acts from step t + 1);
- floor and foot friction drawn uniformly in [0.5, 1.25];
- link masses and the torso's CoM as in training's domain randomization (``rpgkit.sim.randomization``:
  the 22 link masses x U[0.9, 1.1], inertia alike; torso CoM offset U[-(0.05, 0.05, 0.01), +] m);
- random pushes: every U[1, 3] s the pelvis's horizontal velocity gets a kick uniform in +-0.3 m/s per
  axis (training pushes 0.1 m/s every 5-10 s, which a 4-6 s clip would rarely see).

The same seed gives the same draw, so two runs print the same tables.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.sim.randomization import DomainRandConfig, ModelRandomizer, WorldParams


@dataclass(frozen=True)
class PerturbConfig:
    """Ranges of the ``--perturb`` preset (uniform draws; see the module docstring).

    Attributes:
        obs_noise: observation-noise level (``Sim2SimConfig.obs_noise``).
        control_delay: observation-to-target delay [s].
        friction: range of the floor/foot sliding friction.
        link_mass_scale: range of the 22 link-mass multipliers.
        base_com_offset: half-ranges of the torso CoM offset along x, y, z [m].
        push_interval: range of the time between pushes [s] (the first push after one interval).
        push_max_lin_vel: each push adds U[-this, this] to the pelvis x and y velocity [m/s]; 0: no pushes.
    """

    obs_noise: float = 1.0
    control_delay: float = 0.02
    friction: tuple[float, float] = (0.5, 1.25)
    link_mass_scale: tuple[float, float] = (0.9, 1.1)
    base_com_offset: tuple[float, float, float] = (0.05, 0.05, 0.01)
    push_interval: tuple[float, float] = (1.0, 3.0)
    push_max_lin_vel: float = 0.3

    def __post_init__(self) -> None:
        lo, hi = self.push_interval
        if not 0 < lo <= hi:
            raise RpgkitError(f"perturb: push_interval must be 0 < lo <= hi, got {self.push_interval}")
        if self.obs_noise < 0 or self.control_delay < 0 or self.push_max_lin_vel < 0:
            raise RpgkitError("perturb: obs_noise, control_delay and push_max_lin_vel must be >= 0")

    def sample(self, seed: int, duration: float) -> Perturbation:
        """One trial's disturbances for a rollout of ``duration`` seconds."""
        rng = np.random.default_rng(seed)
        dr = DomainRandConfig(link_mass_scale=self.link_mass_scale, base_com_offset=self.base_com_offset,
                              friction=self.friction, kp_scale=(1.0, 1.0), kd_scale=(1.0, 1.0),
                              ctrl_delay_substeps=(0, 0))
        params = WorldParams.nominal(1, 1)
        params.sample_into(np.array([0]), dr, rng)
        pushes = []
        t = rng.uniform(*self.push_interval)
        while self.push_max_lin_vel > 0 and t < duration:
            pushes.append((float(t), *rng.uniform(-self.push_max_lin_vel, self.push_max_lin_vel, size=2)))
            t += rng.uniform(*self.push_interval)
        return Perturbation(float(params.friction[0]), params.mass_scale[0].copy(), params.com_offset[0].copy(),
                            tuple(pushes), self.obs_noise, self.control_delay)


@dataclass(frozen=True)
class Perturbation:
    """One trial's draw: friction, the 22 link-mass scales, the torso CoM offset [m], pushes
    ``(time [s], dvx, dvy [m/s])``, observation-noise level and control delay [s]."""

    friction: float
    mass_scale: np.ndarray
    com_offset: np.ndarray
    pushes: tuple[tuple[float, float, float], ...]
    obs_noise: float
    control_delay: float

    def sim_config(self, config):
        """``config`` (a ``Sim2SimConfig``) with this draw's noise level, delay and friction."""
        return replace(config, obs_noise=self.obs_noise, control_delay=self.control_delay, friction=self.friction)

    def apply_to_model(self, model: mujoco.MjModel, nominal: mujoco.MjModel, idx) -> None:
        """Write masses, inertia, CoM and friction into ``model`` relative to the unperturbed ``nominal``
        (``idx``: the robot's ``mj_indices``; the PD gains stay the policy's)."""
        floor = mujoco.mj_name2id(nominal, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        J = len(idx.actuator)
        randomizer = ModelRandomizer(nominal, np.zeros(J), np.zeros(J), idx.actuator, idx.foot_geoms, floor)
        params = WorldParams(self.mass_scale[None], self.com_offset[None], np.array([self.friction]),
                             np.ones((1, J)), np.ones((1, J)), np.zeros(1, dtype=int))
        randomizer.apply(model, params, 0)


class PushSchedule:
    """Hands out the pushes due at each control step of a rollout."""

    def __init__(self, pushes: tuple[tuple[float, float, float], ...]) -> None:
        self._pushes = list(pushes)

    def due(self, t: float) -> np.ndarray | None:
        """The summed xy velocity kick [m/s] of the pushes with time <= ``t`` not yet given (None: none)."""
        kick = None
        while self._pushes and self._pushes[0][0] <= t + 1e-9:
            _, vx, vy = self._pushes.pop(0)
            kick = (kick if kick is not None else np.zeros(2)) + [vx, vy]
        return kick
