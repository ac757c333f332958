"""Retargeting settings: one frozen dataclass, units in the docstring."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from rpgkit.errors import RpgkitError

SOLVERS = ("qp", "mink")


@dataclass(frozen=True)
class RetargetConfig:
    """How a human motion becomes a G1 motion.

    Attributes:
        robot: ``g1_23dof`` or ``g1_29dof``.
        solver: ``qp`` (rpgkit's own QP on MuJoCo Jacobians, fast) or ``mink`` (the same problem through
            mink 1.3.0; ~4x slower, a cross-check).
        smoothing_hz: cut-off of the zero-lag (forward-backward) Butterworth filter on the human joints
            before IK [Hz]; 0 disables it.
        contact_height: a foot is in contact when its ankle or toe is within this height of its
            ground level [m] (human scale) ...
        contact_speed: ... and its horizontal speed is below this [m/s].
        contact_min_frames: contact/flight runs shorter than this are merged into their neighbours.
        contact_ramp_frames: the sole-flat task fades in/out over this many frames of a contact run.
        w_pos: weight of keypoint position tasks, by keypoint group (see ``correspondence``).
        w_stance: weight that pins a stance foot (ankle xy, sole height, toe yaw).
        w_pelvis_rot / w_torso_rot: orientation task weights (pelvis, torso frames from the human).
        w_posture: posture regularization towards the default pose (per rad^2).
        damping: Levenberg-Marquardt damping on the step (per rad^2 / m^2).
        limit_margin: joint limits shrunk by this on each side [rad].
        velocity_scale: joint speed limit = this x the G1 motor limit.
        collision_margin: self-collision pairs closer than this become constraints [m].
        collision_min_dist: minimum kept distance between self-collision capsules [m].
        iters_first / iters: IK iterations for the first frame / for each later frame (warm-started).
        tol: stop iterating a frame when the step is below this (inf-norm, rad or m).
    """

    robot: str = "g1_23dof"
    solver: str = "qp"
    smoothing_hz: float = 6.0
    contact_height: float = 0.05
    contact_speed: float = 0.45
    contact_min_frames: int = 3
    contact_ramp_frames: int = 3
    w_pelvis: float = 20.0
    w_legs: float = 10.0
    w_feet: float = 30.0
    w_arms: float = 8.0
    w_hands: float = 12.0
    w_head: float = 3.0
    w_stance: float = 200.0
    w_pelvis_rot: float = 2.0
    w_torso_rot: float = 4.0
    w_posture: float = 0.02
    damping: float = 0.05
    limit_margin: float = 0.02
    velocity_scale: float = 1.0
    collision_margin: float = 0.04
    collision_min_dist: float = 0.005
    iters_first: int = 60
    iters: int = 1
    tol: float = 2e-3

    def __post_init__(self) -> None:
        from rpgkit.robot import g1

        g1.check_variant(self.robot)
        if self.solver not in SOLVERS:
            raise RpgkitError(f"unknown IK solver {self.solver!r}; valid solvers: {list(SOLVERS)}")
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, int | float) and not isinstance(v, bool) and v < 0:
                raise RpgkitError(f"RetargetConfig.{f.name} must be >= 0, got {v}")
        if self.iters < 1 or self.iters_first < 1:
            raise RpgkitError("RetargetConfig.iters and iters_first must be >= 1")

    def override(self, **kw) -> RetargetConfig:
        valid = [f.name for f in fields(self)]
        bad = [k for k in kw if k not in valid]
        if bad:
            raise RpgkitError(f"unknown RetargetConfig field {bad[0]!r}; valid fields: {valid}")
        return replace(self, **kw)
