"""Preparing reference clips for training: vertical grounding against the simulated G1.

Clips retargeted for another robot description float or sink a few centimetres on rpgkit's G1 (ASAP's
PHC clips stand with the ankles about 6 cm higher than our model's feet allow). Tracking a floating
reference makes every position reward unreachable, so each clip is shifted vertically such that the
supporting foot (the lower ankle of each frame; its lower quartile over the clip, robust to brief dips
and flight phases) sits at the height the ankle-roll link has when the G1 stands on the floor. Offsets
of the rpg_fight clips: jump -0.068 m, punch -0.007, sword 0.000, kick +0.010.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rpgkit.motionlib import RobotMotion
from rpgkit.robot import g1

# Height [m] of the ankle-roll link origin of rpgkit's G1 standing on flat ground (measured in the
# training model: foot spheres 5 mm, 30 mm below the ankle frame, default pose).
STANDING_ANKLE_HEIGHT = 0.039


def ground_level(feet_z: np.ndarray, percentile: float = 25.0) -> float:
    """Height [m] of the clip's floor as its ankles see it: a low percentile of the lower ankle per frame.

    ``feet_z`` is (T, 2), the two ankle-roll link heights.
    """
    return float(np.percentile(feet_z.min(axis=1), percentile))


def ground_offset(m: RobotMotion, percentile: float = 25.0) -> float:
    """Vertical shift [m] that puts the clip's supporting foot on the floor."""
    feet = [list(m.body_names).index(n) for n in g1.FEET_BODY_NAMES]
    return STANDING_ANKLE_HEIGHT - ground_level(m.body_pos_w[:, feet, 2], percentile)


def grounded(m: RobotMotion) -> RobotMotion:
    """A copy of ``m`` (with body poses) shifted vertically by :func:`ground_offset`."""
    if m.body_pos_w is None:
        m = m.with_bodies()
    dz = ground_offset(m)
    shift = np.array([0.0, 0.0, dz])
    return replace(
        m, root_pos=m.root_pos + shift, body_pos_w=m.body_pos_w + shift, meta={**m.meta, "ground_offset_m": dz}
    )


def grounded_library(lib):
    """A ``MotionLib`` with every clip of ``lib`` grounded (same names, skills, robot, device)."""
    return type(lib)(
        [grounded(m) for m in lib.motions], robot=lib.robot, device=lib.device, dtype=lib.dtype, names=lib.names
    )
