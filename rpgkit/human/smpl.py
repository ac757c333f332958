"""The SMPL 24-joint kinematic tree, a built-in rest skeleton, and batched forward kinematics.

Conventions
-----------
* ``poses`` are SMPL axis-angle rotations, ``(T, 24, 3)`` (or flat ``(T, 72)``), each joint's rotation
  relative to its parent, in the SMPL model frame, exactly as AMASS stores them: AMASS's root
  orientation already carries the y-up → z-up turn, so with AMASS data the output is z-up.
* ``offsets`` ``(24, 3)`` [m] are given in rpgkit's **z-up rest frame**: the body stands upright along
  +z, its left is +x and it faces −y. This frame is the SMPL model frame (y-up, facing +z) turned by
  +90° about x (``ZUP_FROM_SMPL``). ``offsets[k]`` (k ≥ 1) is joint k minus its parent in the rest
  pose. ``offsets[0]`` is the pelvis position relative to ``trans``; SMPL adds it *unrotated* in the
  world (the pelvis rotates about itself), so it is stored in world axes, not rest-frame axes.
* Joints out are world positions ``(T, 24, 3)`` [m].

The built-in skeleton
---------------------
``BUILTIN_OFFSETS_ZUP`` was solved, not typed in: ASAP ships, for each of its SMPL clips, the SMPL joint
positions of the same frames (``smpl_joints`` in ``asap/g1/*.pkl``). Joint positions are linear in
the offsets once the rotations from ``poses`` are fixed, so a least-squares solve over all frames of
all four clips gives the 23 offsets (fit residual < 1 µm, i.e. exact). We mirror-average left and
right. That body is the shape PHC fitted to the G1 for these clips (ASAP's ``betas`` are zero), a
short adult; :func:`builtin_offsets` rescales it to a stature.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from rpgkit.errors import RpgkitError

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
    "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_hand", "right_hand",
)
PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)
NUM_JOINTS = 24
# Left joint index -> right joint index (for mirroring).
MIRROR: tuple[int, ...] = tuple(
    JOINT_NAMES.index(n.replace("left_", "right_")) if n.startswith("left_")
    else JOINT_NAMES.index(n.replace("right_", "left_")) if n.startswith("right_") else i
    for i, n in enumerate(JOINT_NAMES)
)

# Rest frame of rpgkit (z-up) from the SMPL model frame (y-up): +90 deg about x, (x, y, z) -> (x, -z, y).
ZUP_FROM_SMPL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

# Solved from ASAP's PHC output (see module docstring), SMPL model frame (y-up), metres, before
# mirror-averaging. Row k = joint k minus its parent. Row 0 (pelvis vs ``trans``): x, y from the
# data; z (depth) is not observable there (ASAP shifted each clip to the ground) and is set to 0.
_SOLVED_OFFSETS_SMPL_FRAME = np.array([
    [0.0094, -0.2223, 0.0],
    [0.0625, -0.0492, -0.0028], [-0.0560, -0.0481, -0.0138], [-0.0020, 0.0594, -0.0025],
    [0.0547, -0.3544, 0.0088], [-0.0600, -0.3407, 0.0078], [0.0015, 0.0891, 0.0272],
    [-0.0054, -0.3331, -0.0265], [0.0095, -0.3374, -0.0205], [-0.0030, 0.0400, -0.0086],
    [0.0557, -0.0508, 0.0897], [-0.0242, -0.0579, 0.0948], [-0.0090, 0.2354, -0.0424],
    [0.0712, 0.1178, -0.0084], [-0.0831, 0.1144, -0.0144], [0.0092, 0.0751, 0.0239],
    [0.0941, 0.0355, -0.0024], [-0.0950, 0.0558, 0.0009], [0.2111, -0.0187, 0.0029],
    [-0.2131, -0.0419, 0.0021], [0.1816, 0.0044, 0.0004], [-0.1921, 0.0059, 0.0024],
    [0.0585, -0.0059, -0.0098], [-0.0589, -0.0031, -0.0057],
])


def _mirror_average(offsets_smpl: np.ndarray) -> np.ndarray:
    """Average each left/right pair with its mirror image (x -> -x); centre joints get x = 0."""
    mirrored = offsets_smpl[list(MIRROR)] * np.array([-1.0, 1.0, 1.0])
    out = 0.5 * (offsets_smpl + mirrored)
    out[0] = offsets_smpl[0]  # the pelvis offset is a world translation, not a bone
    return out


BUILTIN_OFFSETS_ZUP: np.ndarray = np.concatenate(
    [_SOLVED_OFFSETS_SMPL_FRAME[:1], _mirror_average(_SOLVED_OFFSETS_SMPL_FRAME)[1:] @ ZUP_FROM_SMPL.T]
)
BUILTIN_OFFSETS_ZUP.setflags(write=False)

# Crown of the head above the SMPL ``head`` joint, and sole below the ``foot`` (toe-ball) joint, as
# fractions of the head-joint-to-sole height; used only to turn a skeleton into a stature.
_CROWN_FRACTION = 0.085
_SOLE_BELOW_FOOT_JOINT = 0.02  # m, at 1.66 m stature
DEFAULT_HEIGHT = 1.66  # m, GMR's stature for betas[0] = 0


def rest_joints(offsets: np.ndarray) -> np.ndarray:
    """Rest-pose joint positions (24, 3) in the z-up rest frame, pelvis at ``offsets[0]`` (world axes)."""
    offsets = np.asarray(offsets, dtype=np.float64)
    pos = np.zeros((NUM_JOINTS, 3))
    pos[0] = offsets[0]
    for k in range(1, NUM_JOINTS):
        pos[k] = pos[PARENTS[k]] + offsets[k]
    return pos


def stature(offsets: np.ndarray) -> float:
    """Standing height [m] of a rest skeleton: sole to crown (documented constants above)."""
    p = rest_joints(offsets)
    head_above_foot = p[15, 2] - min(p[10, 2], p[11, 2])
    sole = _SOLE_BELOW_FOOT_JOINT * head_above_foot / 1.40
    return float((head_above_foot + sole) * (1.0 + _CROWN_FRACTION))


def height_from_betas(betas: np.ndarray | None) -> float:
    """Approximate stature from SMPL betas without a body model: 1.66 m + 0.1 m per unit of betas[0]."""
    if betas is None or np.size(betas) == 0:
        return DEFAULT_HEIGHT
    return float(DEFAULT_HEIGHT + 0.1 * float(np.asarray(betas).reshape(-1)[0]))


def builtin_offsets(height: float | None = None, betas: np.ndarray | None = None) -> np.ndarray:
    """The built-in skeleton (24, 3) [m], z-up rest frame, uniformly scaled to ``height`` [m].

    Without ``height`` the stature comes from ``betas`` (:func:`height_from_betas`); without both it is
    :data:`DEFAULT_HEIGHT`. A body model gives exact shapes instead (:mod:`rpgkit.human.body_model`).
    """
    target = float(height) if height is not None else height_from_betas(betas)
    if not 0.5 <= target <= 2.5:
        raise RpgkitError(f"human height must be in [0.5, 2.5] m, got {target}")
    return BUILTIN_OFFSETS_ZUP * (target / stature(BUILTIN_OFFSETS_ZUP))


def offsets_from_rest_joints_smpl_frame(joints_smpl: np.ndarray) -> np.ndarray:
    """Offsets (24, 3) in rpgkit's convention from rest joint positions in the SMPL model frame (24, 3)."""
    j = np.asarray(joints_smpl, dtype=np.float64)
    rel = j[1:] - j[list(PARENTS[1:])]
    return np.concatenate([j[:1], rel @ ZUP_FROM_SMPL.T])


def as_pose_array(poses: np.ndarray, path: object = "<poses>") -> np.ndarray:
    """SMPL-24 axis-angle ``(T, 24, 3)`` from ``(T, 72)``, ``(T, 156)`` (SMPL-H), ``(T, 165)`` (SMPL-X)
    or ``(T, 24, 3)``. SMPL-H/X share the first 22 joints; their hands carry no SMPL-24 hand joint, so
    joints 22/23 get zero rotation (the hand is rigid on the wrist)."""
    from rpgkit.errors import MotionFormatError

    p = np.asarray(poses, dtype=np.float64)
    if p.ndim == 3 and p.shape[1:] == (24, 3):
        return p
    if p.ndim != 2 or p.shape[1] not in (72, 156, 165, 66):
        raise MotionFormatError(path, "poses", f"expected (T, 72|156|165) axis-angle, got {p.shape}")
    if p.shape[1] == 72:
        return p.reshape(-1, 24, 3)
    out = np.zeros((p.shape[0], 24, 3))
    out[:, :22] = p[:, :66].reshape(-1, 22, 3)
    return out


def smpl_fk(poses: np.ndarray, trans: np.ndarray, offsets: np.ndarray | None = None,
            return_rotations: bool = False):
    """World joint positions of SMPL-24 for every frame.

    Args:
        poses: (T, 24, 3) or (T, 72|156|165) axis-angle [rad], SMPL convention (see module docstring).
        trans: (T, 3) root translation [m].
        offsets: (24, 3) rest offsets [m] in rpgkit's z-up convention; default the built-in skeleton
            at :data:`DEFAULT_HEIGHT` (``builtin_offsets()``).
        return_rotations: also return the global joint rotations (T, 24, 3, 3) in the SMPL body frame.

    Returns:
        joints (T, 24, 3) [m], plus rotations when asked.
    """
    aa = as_pose_array(poses)
    T = aa.shape[0]
    trans = np.asarray(trans, dtype=np.float64).reshape(T, 3)
    off = builtin_offsets() if offsets is None else np.asarray(offsets, dtype=np.float64)
    if off.shape != (24, 3):
        raise RpgkitError(f"smpl_fk: offsets must be (24, 3), got {off.shape}")
    bone = off[1:] @ ZUP_FROM_SMPL  # back to the SMPL model frame, where the rotations act
    local = Rotation.from_rotvec(aa.reshape(-1, 3)).as_matrix().reshape(T, 24, 3, 3)
    glob = np.empty_like(local)
    pos = np.empty((T, 24, 3))
    glob[:, 0] = local[:, 0]
    pos[:, 0] = trans + off[0]
    for k in range(1, 24):
        p = PARENTS[k]
        glob[:, k] = glob[:, p] @ local[:, k]
        pos[:, k] = pos[:, p] + glob[:, p] @ bone[k - 1]
    return (pos, glob) if return_rotations else pos
