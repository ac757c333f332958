"""Per-world domain randomization of the G1 model: link masses, base CoM, friction, PD gains, control
delay and pushes. Defaults follow PBHC's ``domain_rand/main.yaml`` (anchors/training.md §4.3).

Model parameters are sampled per world and written into that world's own ``MjModel`` copy (the arrays
of a compiled model are writable, so re-sampling on reset costs microseconds, no recompilation).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.robot import g1

# Links whose masses are randomized (the critic sees their scales): the 24 bodies less the two light
# waist intermediates (0.21 and 0.09 kg) -> the paper's 22 values.
MASS_RANDOMIZED_LINKS = tuple(n for n in g1.BODY_NAMES_24 if n not in ("waist_yaw_link", "waist_roll_link"))
COM_RANDOMIZED_LINK = "torso_link"  # the "base" whose CoM is offset (as ASAP/PBHC do)


@dataclass(frozen=True)
class DomainRandConfig:
    """Ranges of the per-world randomization (uniform in each range).

    Attributes:
        enabled: master switch; when False every world uses the nominal model.
        link_mass_scale: multiplier of each of the 22 ``MASS_RANDOMIZED_LINKS`` masses (inertia scaled alike).
        base_com_offset: half-range of the torso CoM offset along x, y, z [m].
        friction: foot/floor sliding friction coefficient.
        kp_scale, kd_scale: multipliers of the PD gains (per joint).
        ctrl_delay_substeps: inclusive range of the control delay in physics steps (5 ms each).
        push_interval_s: time between pushes [s]; ``push_max_lin_vel`` <= 0 disables pushes.
        push_max_lin_vel: the root's xy velocity gets a kick uniform in +-this [m/s].
    """

    enabled: bool = True
    link_mass_scale: tuple[float, float] = (0.9, 1.1)
    base_com_offset: tuple[float, float, float] = (0.05, 0.05, 0.01)
    friction: tuple[float, float] = (0.2, 1.2)
    kp_scale: tuple[float, float] = (0.9, 1.1)
    kd_scale: tuple[float, float] = (0.9, 1.1)
    ctrl_delay_substeps: tuple[int, int] = (0, 2)
    push_interval_s: tuple[float, float] = (5.0, 10.0)
    push_max_lin_vel: float = 0.1

    def __post_init__(self) -> None:
        for name in (
            "link_mass_scale",
            "friction",
            "kp_scale",
            "kd_scale",
            "ctrl_delay_substeps",
            "push_interval_s",
        ):
            lo, hi = getattr(self, name)
            if lo > hi or lo < 0:
                raise RpgkitError(f"domain randomization: field {name!r} must be a range 0 <= lo <= hi, got {(lo, hi)}")


@dataclass
class WorldParams:
    """Sampled parameters of N worlds (what the critic sees: ``com_offset`` and ``mass_scale``)."""

    mass_scale: np.ndarray  # (N, 22)
    com_offset: np.ndarray  # (N, 3) m
    friction: np.ndarray  # (N,)
    kp_scale: np.ndarray  # (N, J)
    kd_scale: np.ndarray  # (N, J)
    ctrl_delay: np.ndarray  # (N,) int, physics steps

    @staticmethod
    def nominal(num_worlds: int, num_joints: int) -> WorldParams:
        return WorldParams(
            np.ones((num_worlds, len(MASS_RANDOMIZED_LINKS))),
            np.zeros((num_worlds, 3)),
            np.ones(num_worlds),
            np.ones((num_worlds, num_joints)),
            np.ones((num_worlds, num_joints)),
            np.zeros(num_worlds, dtype=int),
        )

    def sample_into(self, ids: np.ndarray, cfg: DomainRandConfig, rng: np.random.Generator) -> None:
        """Draw new parameters for worlds ``ids`` (no-op when ``cfg.enabled`` is False)."""
        if not cfg.enabled or len(ids) == 0:
            return
        n, J = len(ids), self.kp_scale.shape[1]
        self.mass_scale[ids] = rng.uniform(*cfg.link_mass_scale, size=(n, self.mass_scale.shape[1]))
        half = np.asarray(cfg.base_com_offset)
        self.com_offset[ids] = rng.uniform(-half, half, size=(n, 3))
        self.friction[ids] = rng.uniform(*cfg.friction, size=n)
        self.kp_scale[ids] = rng.uniform(*cfg.kp_scale, size=(n, J))
        self.kd_scale[ids] = rng.uniform(*cfg.kd_scale, size=(n, J))
        lo, hi = cfg.ctrl_delay_substeps
        self.ctrl_delay[ids] = rng.integers(lo, hi + 1, size=n)


class ModelRandomizer:
    """Writes one world's sampled parameters into its own model copy, relative to the nominal model."""

    def __init__(
        self,
        nominal: mujoco.MjModel,
        kp: np.ndarray,
        kd: np.ndarray,
        actuator: np.ndarray,
        foot_geoms: np.ndarray,
        floor_geom: int,
    ) -> None:
        self.nominal = nominal
        self.mass_body = np.array(
            [mujoco.mj_name2id(nominal, mujoco.mjtObj.mjOBJ_BODY, n) for n in MASS_RANDOMIZED_LINKS]
        )
        self.com_body = mujoco.mj_name2id(nominal, mujoco.mjtObj.mjOBJ_BODY, COM_RANDOMIZED_LINK)
        self.kp, self.kd, self.actuator = np.asarray(kp), np.asarray(kd), np.asarray(actuator)
        self.friction_geoms = np.concatenate([np.asarray(foot_geoms).ravel(), [floor_geom]])

    def apply(self, model: mujoco.MjModel, p: WorldParams, i: int) -> None:
        nom = self.nominal
        b = self.mass_body
        model.body_mass[b] = nom.body_mass[b] * p.mass_scale[i]
        model.body_inertia[b] = nom.body_inertia[b] * p.mass_scale[i][:, None]
        model.body_ipos[self.com_body] = nom.body_ipos[self.com_body] + p.com_offset[i]
        # MuJoCo takes the max of the two geoms' friction: set feet and floor alike.
        model.geom_friction[self.friction_geoms, 0] = p.friction[i]
        kp, kd = self.kp * p.kp_scale[i], self.kd * p.kd_scale[i]
        if nom.actuator_biastype[self.actuator[0]] == mujoco.mjtBias.mjBIAS_AFFINE:
            model.actuator_gainprm[self.actuator, 0] = kp
            model.actuator_biasprm[self.actuator, 1] = -kp
            model.actuator_biasprm[self.actuator, 2] = -kd
