"""The same per-frame IK written with mink 1.3.0 (``RetargetConfig(solver="mink")``, ``--solver mink``).

Same tasks and weights as :class:`rpgkit.retarget.ik.G1FrameIK`: a ``FrameTask`` per keypoint site
(position), pelvis/torso orientation ``FrameTask``s, stance soles as height-only ``FrameTask``s, a
``PostureTask``; limits: ``ConfigurationLimit`` (with the margin), ``VelocityLimit`` (G1 motor limits x
``velocity_scale``), ``CollisionAvoidanceLimit`` for the self-collision capsules and for the soles and
capsules against the floor. mink builds and solves the same QP (DAQP) in Python with more overhead per
call, so this path is ~4x slower (``benchmarks/retarget_speed.py``); it is the cross-check of the fast
solver and the reference for anyone extending the task set with mink's other tasks. Known gap: with
one ``solve_ik`` per frame mink's collision limit lets capsules interpenetrate by 1-2 mm on some
frames (arm vs pelvis; counted by the report's ``self_collision_frames``); the default ``qp`` solver
re-steps such frames and keeps zero.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np

from rpgkit.retarget.config import RetargetConfig
from rpgkit.retarget.correspondence import GROUP, KEYPOINT_NAMES, KEYPOINTS
from rpgkit.robot import load_robot


class MinkFrameIK:
    """Drop-in for :class:`~rpgkit.retarget.ik.G1FrameIK` (same ``reset``/``solve``/attributes)."""

    def __init__(self, cfg: RetargetConfig) -> None:
        self.cfg = cfg
        self.robot = load_robot(cfg.robot, self_collision=True)
        spec = self.robot.spec()
        for name in KEYPOINT_NAMES:
            body, off = KEYPOINTS[name]
            spec.body(body).add_site(name=f"kp_{name}", pos=list(off))
        m = self.model = spec.compile()
        idx = self.robot.mj_indices(m)
        self.qpos_idx = idx.qpos
        self.sole_names = [m.geom(int(g)).name for g in idx.foot_geoms.reshape(-1)]
        for g, name in zip(idx.foot_geoms.reshape(-1), self.sole_names, strict=True):
            spec_body = spec.body(m.body(int(m.geom_bodyid[g])).name)
            spec_body.add_site(name=f"sole_{name}", pos=list(m.geom_pos[g]))
        m = self.model = spec.compile()
        self.conf = mink.Configuration(m)
        # mink multiplies residuals by `cost` before squaring: cost = sqrt(our squared-error weight).
        r = np.sqrt
        self.kp_tasks = [mink.FrameTask(f"kp_{n}", "site", position_cost=r(getattr(cfg, f"w_{GROUP[n]}")),
                                        orientation_cost=0.0) for n in KEYPOINT_NAMES]
        self.rot_tasks = [mink.FrameTask(b, "body", position_cost=0.0, orientation_cost=r(w))
                          for b, w in (("pelvis", cfg.w_pelvis_rot), ("torso_link", cfg.w_torso_rot))]
        self.sole_tasks = [mink.FrameTask(f"sole_{n}", "site", position_cost=[0.0, 0.0, r(cfg.w_stance)],
                                          orientation_cost=0.0) for n in self.sole_names]
        self.sole_radius = float(m.geom_size[m.geom(self.sole_names[0]).id, 0])
        self.posture = mink.PostureTask(m, cost=r(cfg.w_posture))
        q0 = m.key_qpos[0].copy()
        self.posture.set_target(q0)
        vel = {n: float(v) * cfg.velocity_scale
               for n, v in zip(self.robot.joint_names, self.robot.velocity_limit, strict=True)}
        capsules = [m.geom(g).name for g in range(m.ngeom) if m.geom(g).name.endswith("_collision")]
        arms = [c for c in capsules if "shoulder" in c or "elbow" in c]
        body = [c for c in capsules if c.startswith(("torso", "pelvis"))]
        legs_l = [c for c in capsules if c.startswith("left_") and c not in arms]
        legs_r = [c for c in capsules if c.startswith("right_") and c not in arms]
        pairs = [(arms, body), (legs_l, legs_r), ([*capsules, *self.sole_names], ["floor"])]
        self.limits = [mink.ConfigurationLimit(m, min_distance_from_limits=cfg.limit_margin),
                       mink.CollisionAvoidanceLimit(m, pairs, gain=1.0,
                                                    minimum_distance_from_collisions=cfg.collision_min_dist + 0.005,
                                                    collision_detection_distance=cfg.collision_margin)]
        self.vel_limit = mink.VelocityLimit(m, vel)
        self.q0 = q0
        self.qpos = q0.copy()
        self.iterations = self.qp_solves = 0
        self.ankle_k = [KEYPOINT_NAMES.index(f"{s}_ankle_roll_link") for s in ("left", "right")]
        self.toe_k = [KEYPOINT_NAMES.index(f"{s}_toe") for s in ("left", "right")]

    def reset(self, root_pos: np.ndarray, root_rot: np.ndarray) -> None:
        self.qpos = self.q0.copy()
        self.qpos[:3] = root_pos
        mujoco.mju_mat2Quat(self.qpos[3:7], np.ascontiguousarray(root_rot).reshape(-1))
        self.conf.update(self.qpos)

    def solve(self, targets: np.ndarray, pelvis_rot: np.ndarray, torso_rot: np.ndarray, stance: np.ndarray,
              q_prev: np.ndarray | None, dt: float, iters: int) -> np.ndarray:
        cfg = self.cfg
        stance = np.asarray(stance, dtype=np.float64)
        for k, task in enumerate(self.kp_tasks):
            w = getattr(cfg, f"w_{GROUP[KEYPOINT_NAMES[k]]}")
            if k in self.ankle_k or k in self.toe_k:
                side = self.ankle_k.index(k) if k in self.ankle_k else self.toe_k.index(k)
                w = cfg.w_stance if stance[side] > 0 else w
            task.set_position_cost(np.sqrt(w))
            task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.identity(), targets[k]))
        for task, R in zip(self.rot_tasks, (pelvis_rot, torso_rot), strict=True):
            task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), np.zeros(3)))
        tasks = [*self.kp_tasks, *self.rot_tasks, self.posture]
        for i, task in enumerate(self.sole_tasks):
            if stance[i // 4] > 0:
                task.set_position_cost([0.0, 0.0, np.sqrt(cfg.w_stance * stance[i // 4])])
                task.set_target(mink.SE3.from_rotation_and_translation(
                    mink.SO3.identity(), np.array([0.0, 0.0, self.sole_radius])))
                tasks.append(task)
        # mink's VelocityLimit bounds the step per call; over a frame of `iters` calls it gets dt / iters.
        limits = self.limits if q_prev is None else [*self.limits, self.vel_limit]
        h = dt / max(iters, 1)
        for _ in range(iters):
            v = mink.solve_ik(self.conf, tasks, h, "daqp", damping=cfg.damping, limits=limits)
            self.conf.integrate_inplace(v, h)
            self.iterations += 1
            self.qp_solves += 1
        self.qpos = self.conf.q.copy()
        return self.qpos.copy()
