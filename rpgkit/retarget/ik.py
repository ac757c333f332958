"""Per-frame differential IK on the G1 MuJoCo model, warm-started from the previous frame.

Each iteration solves one QP in the joint-velocity step ``dq`` (nv = 6 root + J joints)::

    min  sum_k w_k |J_k dq - e_k|^2  +  w_post |q + dq - q_default|^2_joints  +  damping |dq|^2
    s.t. joint limits (shrunk by a margin), joint speed limits over the frame (from the frame rate),
         distance rows for every collision pair closer than a margin (arms/torso, leg/leg capsules,
         and every foot sphere or capsule against the floor: no penetration)

with position tasks for the keypoints, orientation tasks for pelvis and torso, and, for a stance foot,
height tasks on its four sole spheres. Jacobians come from MuJoCo (``mj_jac``); the QP goes to DAQP,
the dual active-set solver mink uses, and is skipped when the unconstrained step is already feasible.
"""

from __future__ import annotations

import daqp
import mujoco
import numpy as np

from rpgkit.retarget.config import RetargetConfig
from rpgkit.retarget.correspondence import GROUP, KEYPOINT_NAMES, KEYPOINTS
from rpgkit.robot import load_robot

_BIG = 1e20


def _rot_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a 3x3 rotation matrix (robust near 0 and pi)."""
    cos = np.clip((np.trace(R) - 1.0) * 0.5, -1.0, 1.0)
    angle = np.arccos(cos)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6:
        return 0.5 * w
    if np.pi - angle < 1e-4:
        axis = np.sqrt(np.maximum((np.diag(R) + 1.0) * 0.5, 0.0))
        axis *= np.sign(w) + (w == 0)
        return angle * axis / max(np.linalg.norm(axis), 1e-9)
    return angle / (2.0 * np.sin(angle)) * w


class G1FrameIK:
    """IK state for one clip: the model (with self-collision capsules), current qpos and limits."""

    def __init__(self, cfg: RetargetConfig) -> None:
        self.cfg = cfg
        self.robot = load_robot(cfg.robot, self_collision=True)
        m = self.model = self.robot.spec().compile()  # our own copy: margins are edited below
        idx = self.robot.mj_indices(m)
        for g in range(m.ngeom):  # capsule contacts (and hence constraint rows) appear within this margin
            if m.geom_contype[g] or m.geom_conaffinity[g]:
                m.geom_margin[g] = cfg.collision_margin
        # Sole spheres vs floor get their own rows (cheaper than contacts): keep them out of mj_collision.
        m.geom_contype[idx.foot_geoms.reshape(-1)] = 0
        m.geom_conaffinity[idx.foot_geoms.reshape(-1)] = 0
        m.geom_margin[m.geom("floor").id] = 0.0
        self.data = mujoco.MjData(m)
        self.qpos_idx, self.dof_idx = idx.qpos, idx.qvel
        self.kp_body = np.array([m.body(KEYPOINTS[k][0]).id for k in KEYPOINT_NAMES])
        self.kp_off = np.array([KEYPOINTS[k][1] for k in KEYPOINT_NAMES])
        self.kp_weight = np.array([getattr(cfg, f"w_{GROUP[k]}") for k in KEYPOINT_NAMES])
        self.foot_body = idx.foot_body
        self.foot_geoms = idx.foot_geoms
        self.sole_geoms = idx.foot_geoms.reshape(-1)  # (8,) left 4 then right 4
        self.sole_bodies = m.geom_bodyid[self.sole_geoms]
        self.sole_radius = m.geom_size[self.sole_geoms, 0]
        self.pelvis_body, self.torso_body = m.body("pelvis").id, m.body("torso_link").id
        self.ankle_k = [KEYPOINT_NAMES.index(f"{s}_ankle_roll_link") for s in ("left", "right")]
        self.toe_k = [KEYPOINT_NAMES.index(f"{s}_toe") for s in ("left", "right")]
        self.lower = self.robot.joint_lower + cfg.limit_margin
        self.upper = self.robot.joint_upper - cfg.limit_margin
        self.vmax = self.robot.velocity_limit * cfg.velocity_scale
        self.q_default = self.robot.default_joint_pos.copy()
        self.floor_geom = m.geom("floor").id
        self.qpos = np.zeros(m.nq)
        self._fresh = False  # data holds kinematics + contacts of self.qpos
        self._diag = np.full(m.nv, cfg.damping)
        self._diag[self.dof_idx] += cfg.w_posture
        self._lo_base = np.full(m.nv, -_BIG)
        self._hi_base = np.full(m.nv, _BIG)
        self.root_body = int(m.body_rootid[self.pelvis_body])
        # ancestor_dofs[b, i]: dof i moves body b (i belongs to b or one of its ancestors).
        self.ancestor_dofs = np.zeros((m.nbody, m.nv))
        for b in range(m.nbody):
            a = b
            while a > 0:
                self.ancestor_dofs[b, m.dof_bodyid == a] = 1.0
                a = m.body_parentid[a]
        self.qp_solves = 0
        self.iterations = 0

    # -- building blocks -------------------------------------------------------------------------
    def reset(self, root_pos: np.ndarray, root_rot: np.ndarray) -> None:
        """Start at the default pose, root at ``root_pos`` with rotation matrix ``root_rot``."""
        self.qpos[:] = 0
        self.qpos[:3] = root_pos
        mujoco.mju_mat2Quat(self.qpos[3:7], np.ascontiguousarray(root_rot).reshape(-1))
        self.qpos[self.qpos_idx] = np.clip(self.q_default, self.lower, self.upper)
        self._fresh = False

    def _forward(self) -> None:
        d = self.data
        d.qpos[:] = self.qpos
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)

    def point_jacobians(self, points: np.ndarray, bodies: np.ndarray) -> np.ndarray:
        """Translational Jacobians (N, 3, nv) of world points fixed to ``bodies`` (what ``mj_jac`` gives,
        for all points at once): column i = cdof_lin_i + cdof_ang_i x (p - c) on the body's ancestors."""
        d = self.data
        cdof = d.cdof  # (nv, 6): [angular, linear] at the subtree centre of mass of the root body
        off = (points - d.subtree_com[self.root_body]).T[:, :, None]  # (3, N, 1)
        w = cdof[:, :3].T[:, None, :]  # (3, 1, nv)
        v = cdof[:, 3:].T[:, None, :]
        lin = np.stack([v[0] + w[1] * off[2] - w[2] * off[1],  # v + w x off, each (N, nv)
                        v[1] + w[2] * off[0] - w[0] * off[2],
                        v[2] + w[0] * off[1] - w[1] * off[0]], axis=1)
        return lin * self.ancestor_dofs[bodies][:, None, :]

    def _contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Capsule contact pairs within the margin: (points (n,3), body pairs (n,2), normals, dmin - dist)."""
        m, d = self.model, self.data
        n = d.ncon  # mj_collision was run on the current qpos by the caller
        if n == 0:
            z = np.zeros((0, 3))
            return z, np.zeros((0, 2), dtype=int), z, np.zeros(0)
        con = d.contact
        geom = np.asarray(con.geom[:n])
        floor = (geom == self.floor_geom).any(axis=1)
        low = np.where(floor, 0.0, self.cfg.collision_min_dist) - np.asarray(con.dist[:n])
        return np.asarray(con.pos[:n]), m.geom_bodyid[geom], np.asarray(con.frame[:n, :3]), low

    def _qp(self, H, g, lo, hi, C, clo, q, dq_free) -> np.ndarray:
        """The constrained step. If the speed limit and the distance rows conflict (e.g. a foot must
        leave the floor faster than the joints may move), distances win; then joint limits alone."""
        jd = self.dof_idx
        attempts = [(lo, hi, C, clo)]
        lim_lo, lim_hi = lo.copy(), hi.copy()
        lim_lo[jd] = np.minimum(self.lower - q, 0.0)
        lim_hi[jd] = np.maximum(self.upper - q, 0.0)
        attempts += [(lim_lo, lim_hi, C, clo), (lim_lo, lim_hi, C[:0], clo[:0])]
        for a_lo, a_hi, a_C, a_clo in attempts:
            bu = np.concatenate([a_hi, np.full(len(a_clo), _BIG)])
            bl = np.concatenate([a_lo, a_clo])
            x, _, flag, _ = daqp.solve(H, -g, np.ascontiguousarray(a_C), bu, bl, np.zeros(bu.size, dtype=np.intc))
            self.qp_solves += 1
            if flag >= 1:
                return x
        return np.clip(dq_free, lim_lo, lim_hi)

    def solve(self, targets: np.ndarray, pelvis_rot: np.ndarray, torso_rot: np.ndarray, stance: np.ndarray,
              q_prev: np.ndarray | None, dt: float, iters: int) -> np.ndarray:
        """Move ``self.qpos`` towards the frame's targets; returns the new qpos (copy).

        Args:
            targets: (K, 3) keypoint positions [m]. pelvis_rot/torso_rot: (3, 3) target frames.
            stance: (2,) left/right contact weight in [0, 1]: > 0 pins the foot (ankle, toe) with the stance
                weight; the sole-flat task is scaled by it, so a landing foot flattens over a few frames.
            q_prev: previous frame's joint angles (J,) for the speed limit, or None (first frame).
            dt: frame period [s].
        """
        m, cfg = self.model, self.cfg
        nv = m.nv
        w = self.kp_weight.copy()
        stance = np.asarray(stance, dtype=np.float64)
        for i in range(2):
            if stance[i] > 0:
                w[self.ankle_k[i]] = w[self.toe_k[i]] = cfg.w_stance
        sqrt_w = np.sqrt(w)[:, None, None]
        jd = self.dof_idx
        stance_sole = np.repeat(stance > 0, 4)
        ws = np.sqrt(cfg.w_stance * np.repeat(stance, 4)[stance_sole])[:, None]
        wr = np.sqrt([cfg.w_pelvis_rot, cfg.w_torso_rot])
        rot_targets = (pelvis_rot, torso_rot)
        K = len(self.kp_body)
        extra = 0
        it = 0
        while it < iters + extra:
            it += 1
            if not self._fresh:  # _violated() may have left kinematics and contacts of this qpos
                self._forward()
                mujoco.mj_collision(m, self.data)
            self._fresh = False
            d = self.data
            xmat = d.xmat[self.kp_body].reshape(-1, 3, 3)
            p = d.xpos[self.kp_body] + np.einsum("kij,kj->ki", xmat, self.kp_off)
            sole = d.geom_xpos[self.sole_geoms]
            cpos, cbody, cnormal, clo = self._contacts()
            nc = len(clo)
            # One batched Jacobian for keypoints, sole spheres and both sides of every contact.
            Jall = self.point_jacobians(np.concatenate([p, sole, cpos, cpos]),
                                        np.concatenate([self.kp_body, self.sole_bodies, cbody[:, 1], cbody[:, 0]]))
            Jsole = Jall[K:K + 8, 2, :]
            rows = [(sqrt_w * Jall[:K]).reshape(-1, nv), ws * Jsole[stance_sole]]
            errs = [(sqrt_w[:, :, 0] * (targets - p)).reshape(-1),
                    ws[:, 0] * (self.sole_radius - sole[:, 2])[stance_sole]]
            for j, body in enumerate((self.pelvis_body, self.torso_body)):
                jacr = d.cdof[:, :3].T * self.ancestor_dofs[body]
                rows.append(wr[j] * jacr)
                errs.append(wr[j] * _rot_log(rot_targets[j] @ d.xmat[body].reshape(3, 3).T))
            # Distance rows C dq >= lo: capsule pairs, then every sole sphere within reach of the floor
            # (a swinging foot moves up to ~10 cm per frame at 30 Hz). A stance sole may sink 1 mm so the
            # flat-foot task and the floor row do not fight over numerical noise.
            height = sole[:, 2] - self.sole_radius
            near = height < 0.12
            C = np.concatenate([np.einsum("ni,niv->nv", cnormal, Jall[K + 8:K + 8 + nc] - Jall[K + 8 + nc:]),
                                Jsole[near]])
            clo = np.concatenate([clo, np.where(stance_sole, -1e-3, 0.0)[near] - height[near]])
            A = np.concatenate(rows)
            e = np.concatenate(errs)
            H = A.T @ A
            g = A.T @ e
            H.flat[:: nv + 1] += self._diag  # damping on all dofs + posture on the joints
            q = self.qpos[self.qpos_idx]
            g[jd] += cfg.w_posture * (self.q_default - q)
            lo = self._lo_base.copy()
            hi = self._hi_base.copy()
            lo[jd] = np.minimum(self.lower - q, 0.0)
            hi[jd] = np.maximum(self.upper - q, 0.0)
            if q_prev is not None:
                step = self.vmax * dt
                lo[jd] = np.maximum(lo[jd], np.minimum(q_prev - step - q, 0.0))
                hi[jd] = np.minimum(hi[jd], np.maximum(q_prev + step - q, 0.0))
            dq = np.linalg.solve(H, g)
            tol = 1e-4  # 0.1 mrad / 0.1 mm: what a constraint may be missed by before the QP is called
            feasible = bool(np.all(dq >= lo - tol) and np.all(dq <= hi + tol) and np.all(C @ dq >= clo - tol))
            if not feasible:
                dq = self._qp(H, g, lo, hi, C, clo, q, dq)
            mujoco.mj_integratePos(m, self.qpos, dq, 1.0)
            self.iterations += 1
            if it == iters + extra and extra < 2 and self._violated(targets, stance):
                extra += 1  # a linearized constraint was overshot: one more step from the new point
            elif np.abs(dq).max() < cfg.tol:
                break
        return self.qpos.copy()

    def _violated(self, targets: np.ndarray, stance: np.ndarray) -> bool:
        """True when the current pose breaks a hard constraint (capsules or soles into each other/floor)
        or a stance foot is more than 3 mm off its pinned spot (it would skate)."""
        self._forward()
        d = self.data
        mujoco.mj_collision(self.model, d)
        self._fresh = True  # the next iteration (this frame or the next) starts from this very qpos
        if (d.geom_xpos[self.sole_geoms, 2] - self.sole_radius).min() < -2e-3:
            return True
        for i in range(2):
            if stance[i] > 0 and np.linalg.norm(d.xpos[self.foot_body[i], :2] - targets[self.ankle_k[i], :2]) > 3e-3:
                return True
        n = d.ncon
        return bool(n) and bool((np.asarray(d.contact.dist[:n]) < -1e-3).any())
