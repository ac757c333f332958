"""Per-frame SMPL rotations from 24 target joint positions: IK on a skeleton of fixed bone lengths.

Two stages, both batched over frames (no Python loop over frames):

1. **Analytic start.** Every joint's world rotation is built from two directions: its bone to the
   child must point at the child's target exactly, and a second rest axis is turned as close as
   possible to a second target direction. For hips and shoulders that second direction is the knee or
   elbow hinge axis (normal of the limb plane), faded to the parent's axis as the limb straightens, so
   knees and elbows bend about their own hinge instead of twisting; the pelvis and spine use the hip and
   shoulder lines.
2. **Levenberg-Marquardt refinement** of all joint rotations and the root translation against the
   confidence-weighted position error. The Jacobian is geometric: a small world-frame rotation
   ``w`` at joint ``j`` moves every descendant ``k`` by ``w x (p_k - p_j)``. A joint's twist about its
   own bone is not observable from positions; the damping keeps it at the analytic start. The end
   joints (head, toe-balls, hands) are targets *relative to their parent*: they only set the parent's
   direction and never drag the chain (a noisy hand point would otherwise pull the whole arm).

Rotations follow :func:`rpgkit.human.smpl.smpl_fk`: local axis-angle in the SMPL model frame, the root
rotation maps the SMPL frame into the z-up world, ``pelvis = trans + offsets[0]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from rpgkit.human import smpl

PARENTS = np.asarray(smpl.PARENTS)
NJ = smpl.NUM_JOINTS
_J = {n: i for i, n in enumerate(smpl.JOINT_NAMES)}

# ancestors[k, j]: j is a strict ancestor of k (a rotation at j moves k).
_ANCESTORS = np.zeros((NJ, NJ), dtype=bool)
for _k in range(1, NJ):
    _p = PARENTS[_k]
    while _p >= 0:
        _ANCESTORS[_k, _p] = True
        _p = PARENTS[_p]

# The child whose bone a joint aims at (spine3 has three children: aim at the neck).
_AIM_CHILD = {j: c for c, j in reversed(list(enumerate(PARENTS))) if j >= 0}
_AIM_CHILD[_J["spine3"]] = _J["neck"]
_AIM_CHILD[0] = _J["spine1"]
# Hinge hints: joint -> (hinge joint, grandchild, hinge axis in the SMPL rest frame).
# Knee flexion is +x in the SMPL frame (x left, y up, z forward); elbow flexion is -y (left), +y (right).
_HINGES = {
    _J["left_hip"]: (_J["left_knee"], _J["left_ankle"], np.array([1.0, 0.0, 0.0])),
    _J["right_hip"]: (_J["right_knee"], _J["right_ankle"], np.array([1.0, 0.0, 0.0])),
    _J["left_shoulder"]: (_J["left_elbow"], _J["left_wrist"], np.array([0.0, -1.0, 0.0])),
    _J["right_shoulder"]: (_J["right_elbow"], _J["right_wrist"], np.array([0.0, 1.0, 0.0])),
}
# The hinge hint fades in between these limb bends: below, the plane normal is noise (a straight
# limb, or one that looks hyperextended) and would flip the limb's twist by 180 degrees.
_BEND_START, _BEND_FULL = np.sin(np.deg2rad(10.0)), np.sin(np.deg2rad(30.0))
_X, _Y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
# The second axis a joint keeps from its parent: one that stays perpendicular to its bone as the limb
# bends (the hinge axes): x on the legs, spine and head; y along the arms (bones along x); z at the
# wrists, whose largest motion (flexion, palm down in the rest pose) turns the hand about z.
_SECONDARY = {j: (_Y if any(k in n for k in ("collar", "shoulder", "elbow")) else
                  np.array([0.0, 0.0, 1.0]) if "wrist" in n else _X)
              for j, n in enumerate(smpl.JOINT_NAMES)}


@dataclass(frozen=True)
class IKResult:
    poses: np.ndarray  # (T, 24, 3) local axis-angle [rad]
    trans: np.ndarray  # (T, 3) [m]
    joints: np.ndarray  # (T, 24, 3) world [m]
    residual_m: np.ndarray  # (T, 24) |fitted - target| [m]
    iterations: int


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def _basis(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal frame (..., 3, 3), columns: primary, secondary made perpendicular, their cross."""
    a = _unit(primary)
    b = secondary - np.sum(secondary * a, axis=-1, keepdims=True) * a
    # secondary parallel to primary: fall back to any perpendicular axis
    bad = np.linalg.norm(b, axis=-1) < 1e-6
    if np.any(bad):
        alt = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
        b = np.where(bad[..., None], alt - np.sum(alt * a, axis=-1, keepdims=True) * a, b)
    b = _unit(b)
    return np.stack([a, b, np.cross(a, b)], axis=-1)


def _two_vector_rotation(p_rest, s_rest, p_target, s_target) -> np.ndarray:
    """Rotation R (..., 3, 3) with R p_rest || p_target exactly and R s_rest as near s_target as allowed."""
    return _basis(p_target, s_target) @ np.swapaxes(_basis(p_rest, s_rest), -1, -2)


def _orient_normals(normal: np.ndarray, ref: np.ndarray, trust_ref: float) -> np.ndarray:
    """Flip limb-plane normals ``(T, 3)`` so the hinge axis does not jump by 180 degrees.

    A normal takes the sign of ``ref`` where their cosine is clearly away from zero (``>= trust_ref``),
    else the sign that keeps it closest to the last bent frame's normal. Straight frames (the normal
    is noise there, and the hinge hint has no weight) are left alone. A short loop over frames: the
    sign is a sequential decision.
    """
    out = normal.copy()
    size = np.linalg.norm(normal, axis=-1)
    cos = np.sum(normal * ref, axis=-1) / np.maximum(size * np.linalg.norm(ref, axis=-1), 1e-12)
    last = None
    for t in np.flatnonzero(size >= _BEND_START):
        if last is None or abs(cos[t]) >= trust_ref:
            sign = -1.0 if cos[t] < 0 else 1.0
        else:
            sign = -1.0 if np.dot(normal[t], last) < 0 else 1.0
        out[t] *= sign
        last = out[t]
    return out


def bones_smpl_frame(offsets: np.ndarray) -> np.ndarray:
    """(24, 3) rest bone vectors in the SMPL model frame (row 0 unused, zero)."""
    b = np.zeros((NJ, 3))
    b[1:] = np.asarray(offsets)[1:] @ smpl.ZUP_FROM_SMPL
    return b


def forward(local: np.ndarray, root_pos: np.ndarray, bones: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``local (T, 24, 3, 3)``, pelvis position ``(T, 3)`` -> joints (T, 24, 3), global rotations."""
    T = local.shape[0]
    glob = np.empty_like(local)
    pos = np.empty((T, NJ, 3))
    glob[:, 0] = local[:, 0]
    pos[:, 0] = root_pos
    for k in range(1, NJ):
        p = PARENTS[k]
        glob[:, k] = glob[:, p] @ local[:, k]
        pos[:, k] = pos[:, p] + glob[:, p] @ bones[k]
    return pos, glob


def analytic_rotations(targets: np.ndarray, bones: np.ndarray) -> np.ndarray:
    """Global joint rotations (T, 24, 3, 3) that aim every bone at its child's target."""
    T = targets.shape[0]
    glob = np.tile(np.eye(3), (T, NJ, 1, 1))
    x = np.array([1.0, 0.0, 0.0])
    hips = targets[:, _J["left_hip"]] - targets[:, _J["right_hip"]]
    shoulders = targets[:, _J["left_shoulder"]] - targets[:, _J["right_shoulder"]]
    glob[:, 0] = _two_vector_rotation(bones[_AIM_CHILD[0]], x, targets[:, _AIM_CHILD[0]] - targets[:, 0], hips)
    for k in range(1, NJ):
        parent_rot = glob[:, PARENTS[k]]
        if k not in _AIM_CHILD:  # leaf (feet, head, hands): rigid on the parent
            glob[:, k] = parent_rot
            continue
        c = _AIM_CHILD[k]
        aim = targets[:, c] - targets[:, k]
        if k in (_J["spine1"], _J["spine2"], _J["spine3"]):
            s_rest, s_target = x, shoulders
        elif k in _HINGES:
            h, g, axis = _HINGES[k]
            normal = np.cross(_unit(aim), _unit(targets[:, g] - targets[:, h]))
            inherited = parent_rot @ axis
            # knees bend about the pelvis's left-right axis, never against it; an elbow's reference
            # (the collar's frame) is weak, so its sign mostly follows the previous frames
            normal = _orient_normals(normal, inherited, trust_ref=0.3 if axis[0] != 0 else 0.9)
            bend = np.linalg.norm(normal, axis=-1, keepdims=True)
            w = np.clip((bend - _BEND_START) / (_BEND_FULL - _BEND_START), 0.0, 1.0)
            s_rest, s_target = axis, w * _unit(normal) + (1 - w) * inherited
        else:
            s_rest = _SECONDARY[k]
            s_target = parent_rot @ s_rest
        glob[:, k] = _two_vector_rotation(bones[c], s_rest, aim, s_target)
    return glob


def _local_from_global(glob: np.ndarray) -> np.ndarray:
    local = np.empty_like(glob)
    local[:, 0] = glob[:, 0]
    local[:, 1:] = np.swapaxes(glob[:, PARENTS[1:]], -1, -2) @ glob[:, 1:]
    return local


# The unknowns are the world rotation increments of the joints that move another joint (an end joint's
# rotation moves nothing: its Jacobian columns are zero and its step is zero), then the root translation.
_MOVERS = np.flatnonzero(_ANCESTORS.any(axis=0))
_NM = len(_MOVERS)
_COLUMN = np.full(NJ, -1)
_COLUMN[_MOVERS] = np.arange(_NM)
# (descendant k, ancestor j) pairs: the non-zero 3x3 blocks of the Jacobian
_PAIR_K, _PAIR_J = np.nonzero(_ANCESTORS)
_ROWS = (3 * _PAIR_K[:, None, None] + np.arange(3)[None, :, None]) * np.ones((1, 1, 3), dtype=int)
_COLS = (3 * _COLUMN[_PAIR_J][:, None, None] + np.arange(3)[None, None, :]) * np.ones((1, 3, 1), dtype=int)


def _jacobian(pos: np.ndarray) -> np.ndarray:
    """(T, 72, 3 M + 3): d joint positions / (world rotation increments of the M joints that move others,
    ``_MOVERS``, then the root translation)."""
    T = pos.shape[0]
    r = pos[:, _PAIR_K] - pos[:, _PAIR_J]  # (T, P, 3) = p_k - p_j; w x r = -[r]x w
    blocks = np.zeros((T, len(_PAIR_K), 3, 3))
    blocks[:, :, 0, 1], blocks[:, :, 0, 2] = r[..., 2], -r[..., 1]
    blocks[:, :, 1, 0], blocks[:, :, 1, 2] = -r[..., 2], r[..., 0]
    blocks[:, :, 2, 0], blocks[:, :, 2, 1] = r[..., 1], -r[..., 0]
    J = np.zeros((T, NJ * 3, _NM * 3 + 3))
    J[:, _ROWS, _COLS] = blocks
    J[:, :, _NM * 3:] = np.tile(np.eye(3), (NJ, 1))
    return J


def solve_ik(targets: np.ndarray, weights: np.ndarray, offsets: np.ndarray, iterations: int = 10,
             damping: float = 1e-3, tol_m: float = 1e-3, init: IKResult | None = None) -> IKResult:
    """Fit SMPL rotations and root translation to ``targets (T, 24, 3)`` [m] with ``weights (T, 24)``.

    ``offsets`` (24, 3) is the clip's skeleton in rpgkit's z-up rest convention (bone lengths fixed).
    ``init`` warm-starts from an earlier solution (same skeleton) instead of the analytic start.
    Stops when no frame's weighted squared error improves by more than ``(tol_m)^2`` per joint.
    """
    targets = np.asarray(targets, dtype=np.float64)
    T = targets.shape[0]
    bones = bones_smpl_frame(offsets)
    sw = np.sqrt(np.clip(weights, 0.0, None))  # (T, 24)
    offsets = np.asarray(offsets, dtype=np.float64)
    if init is None:
        local = _local_from_global(analytic_rotations(targets, bones))
        root = targets[:, 0].copy()
    else:
        local = Rotation.from_rotvec(init.poses.reshape(-1, 3)).as_matrix().reshape(T, NJ, 3, 3)
        root = init.trans + offsets[0]
    pos, glob = forward(local, root, bones)

    def cost(p, aim=None):
        tg = targets
        if aim is not None:  # the end joints' targets hang off the parents of ``aim``
            tg = targets.copy()
            tg[:, leaves] = aim[:, leaf_parents] + rel
        return np.sum((sw * np.linalg.norm(tg - p, axis=-1)) ** 2, axis=1)

    leaves = [k for k in range(1, NJ) if k not in PARENTS]
    leaf_parents = PARENTS[leaves]
    rel = targets[:, leaves] - targets[:, leaf_parents]

    def aim_leaves(p):  # end-joint targets follow the fitted parent
        targets[:, leaves] = p[:, leaf_parents] + rel

    targets = targets.copy()
    aim_leaves(pos)
    err = cost(pos)
    lam = np.full(T, damping)
    done = 0
    for done in range(1, iterations + 1):  # noqa: B007 (reported)
        J = _jacobian(pos)
        for leaf, parent in zip(leaves, leaf_parents, strict=True):  # residual rel - (p_leaf - p_parent)
            J[:, 3 * leaf: 3 * leaf + 3] -= J[:, 3 * parent: 3 * parent + 3]
        J *= np.repeat(sw, 3, axis=1)[:, :, None]
        r = ((targets - pos) * sw[..., None]).reshape(T, -1)
        JtJ = np.swapaxes(J, 1, 2) @ J
        g = np.einsum("tki,tk->ti", J, r)
        diag = np.einsum("tii->ti", JtJ)
        A = JtJ + (lam[:, None] * (diag + 1e-3))[:, :, None] * np.eye(JtJ.shape[-1])
        step = np.linalg.solve(A, g[..., None])[..., 0]
        w = np.zeros((T, NJ, 3))
        w[:, _MOVERS] = step[:, : _NM * 3].reshape(T, _NM, 3)
        # a rotation at j turns the whole subtree: cumulative world increment along the chain
        cum = np.empty_like(w)
        cum[:, 0] = w[:, 0]
        for k in range(1, NJ):
            cum[:, k] = cum[:, PARENTS[k]] + w[:, k]
        dR = Rotation.from_rotvec(cum.reshape(-1, 3)).as_matrix().reshape(T, NJ, 3, 3)
        new_local = _local_from_global(dR @ glob)
        new_root = root + step[:, _NM * 3:]
        new_pos, new_glob = forward(new_local, new_root, bones)
        new_err = cost(new_pos, new_pos)
        better = new_err < err
        aim_leaves(np.where(better[:, None, None], new_pos, pos))
        local = np.where(better[:, None, None, None], new_local, local)
        root = np.where(better[:, None], new_root, root)
        pos = np.where(better[:, None, None], new_pos, pos)
        glob = np.where(better[:, None, None, None], new_glob, glob)
        gain = err - np.where(better, new_err, err)
        err = np.where(better, new_err, err)
        lam = np.where(better, lam * 0.3, lam * 10.0)
        if np.percentile(gain, 99) < tol_m**2 * NJ:  # a few hard frames may keep creeping
            break
    poses = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_rotvec().reshape(T, NJ, 3)
    return IKResult(poses, root - offsets[0], pos, np.linalg.norm(targets - pos, axis=-1), done)
