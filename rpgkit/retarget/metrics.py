"""Quality report of any G1 robot motion (ours or a peer's), optionally against scaled human targets.

Keys (issue 3): ``frames``, ``fps_processed``, ``pos_err_mean_mm``, ``pos_err_max_mm`` (scored keypoints
vs the scaled human targets), ``foot_slide_frac`` (share of contact foot-frames whose ankle moves more
than 1 cm in xy since the previous frame), ``penetration_frac`` (frames with any tracked point or sole
sphere bottom below -1 cm), ``penetration_max_mm``, ``float_frac`` (contact foot-frames whose sole is
more than 3 cm above the floor), ``joint_limit_violations`` (joint-frames outside the URDF limits by
more than 1 mrad), ``self_collision_frames`` (frames where any two self-collision capsules
interpenetrate), ``max_joint_vel`` [rad/s], ``max_joint_acc`` [rad/s^2].
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.retarget.correspondence import KEYPOINT_NAMES, KEYPOINTS, SCORED
from rpgkit.robot import load_robot

REPORT_KEYS = ("frames", "fps_processed", "pos_err_mean_mm", "pos_err_max_mm", "foot_slide_frac",
               "penetration_frac", "penetration_max_mm", "float_frac", "joint_limit_violations",
               "self_collision_frames", "max_joint_vel", "max_joint_acc")
SLIDE_M_PER_FRAME = 0.01
PENETRATION_M = -0.01
FLOAT_M = 0.03
LIMIT_TOL = 1e-3


@functools.lru_cache(maxsize=2)
def _model(variant: str) -> mujoco.MjModel:
    return load_robot(variant, self_collision=True).spec().compile()


def trajectory_geometry(motion: RobotMotion) -> dict[str, np.ndarray]:
    """Per-frame FK: keypoints (T, K, 3), lowest sole point per foot (T, 2), ankle (T, 2, 3),
    lowest point of anything tracked (T,), self-collision flag (T,)."""
    robot = load_robot(motion.robot)
    m = _model(motion.robot)
    d = mujoco.MjData(m)
    idx = robot.mj_indices(m)
    q = reorder_joints(motion.joint_pos, motion.joint_names, robot.joint_names)
    T = motion.num_frames
    kb = np.array([m.body(KEYPOINTS[k][0]).id for k in KEYPOINT_NAMES])
    ko = np.array([KEYPOINTS[k][1] for k in KEYPOINT_NAMES])
    floor = m.geom("floor").id
    radius = m.geom_size[idx.foot_geoms[0, 0]][0]
    kp = np.empty((T, len(kb), 3))
    sole = np.empty((T, 2))
    ankle = np.empty((T, 2, 3))
    lowest = np.empty(T)
    selfcol = np.zeros(T, dtype=bool)
    quat = motion.root_quat / np.linalg.norm(motion.root_quat, axis=1, keepdims=True)
    for t in range(T):
        d.qpos[:3], d.qpos[3:7], d.qpos[idx.qpos] = motion.root_pos[t], quat[t], q[t]
        mujoco.mj_kinematics(m, d)
        kp[t] = d.xpos[kb] + np.einsum("kij,kj->ki", d.xmat[kb].reshape(-1, 3, 3), ko)
        sole[t] = d.geom_xpos[idx.foot_geoms][..., 2].min(axis=1) - radius
        ankle[t] = d.xpos[idx.foot_body]
        lowest[t] = min(sole[t].min(), d.site_xpos[idx.track_site][:, 2].min())
        mujoco.mj_collision(m, d)
        for i in range(d.ncon):
            c = d.contact[i]
            if c.dist < 0 and floor not in (c.geom[0], c.geom[1]):
                selfcol[t] = True
                break
    return {"keypoints": kp, "sole": sole, "ankle": ankle, "lowest": lowest, "self_collision": selfcol}


def robot_contacts(geo: dict[str, np.ndarray], fps: float) -> np.ndarray:
    """Contact labels (T, 2) from the robot's own feet (sole within 3 cm, slower than 0.3 m/s)."""
    v = np.linalg.norm(np.gradient(geo["ankle"][..., :2], axis=0), axis=-1) * fps
    return (geo["sole"] < FLOAT_M) & (v < 0.3)


def quality_report(motion: RobotMotion, human=None, targets=None, contact: np.ndarray | None = None,
                   seconds: float | None = None, align_xy: bool = False, cfg=None) -> dict:
    """The issue-3 quality report of a robot motion.

    Args:
        motion: any G1 motion (rpgkit output or an imported peer's).
        human: a :class:`~rpgkit.human.HumanClip` to score against (targets built as the retargeter does);
            or pass ``targets`` (:class:`~rpgkit.retarget.correspondence.Targets`) directly.
        contact: (T, 2) foot contact labels; default the human's (when given), else ``motion.contact``,
            else contacts detected on the robot's feet.
        seconds: processing time, for ``fps_processed`` (None -> null).
        align_xy: remove the mean horizontal offset between motion and targets first (for motions made
            in another world origin).
    """
    T = motion.num_frames
    if human is not None and targets is None:
        from rpgkit.retarget.config import RetargetConfig
        from rpgkit.retarget.correspondence import G1Proportions
        from rpgkit.retarget.pipeline import prepare_targets

        cfg = cfg or RetargetConfig(robot=motion.robot)
        targets, human_contact = prepare_targets(human, cfg, G1Proportions.of(_model(motion.robot)))
        contact = human_contact if contact is None else contact
    geo = trajectory_geometry(motion)
    if contact is None:
        contact = motion.contact > 0.5 if motion.contact is not None else robot_contacts(geo, motion.fps)
    contact = np.asarray(contact, dtype=bool)[:T]
    report: dict = {"frames": int(T), "fps_processed": None if not seconds else round(T / seconds, 1)}
    if targets is not None:
        n = min(T, targets.pos.shape[0])
        sel = [KEYPOINT_NAMES.index(k) for k in SCORED]
        diff = geo["keypoints"][:n, sel] - targets.pos[:n, sel]
        if align_xy:
            diff[..., :2] -= diff[..., :2].mean(axis=(0, 1))
        err = np.linalg.norm(diff, axis=-1)
        report["pos_err_mean_mm"] = round(float(err.mean()) * 1000, 1)
        report["pos_err_max_mm"] = round(float(err.max()) * 1000, 1)
    else:
        report["pos_err_mean_mm"] = report["pos_err_max_mm"] = None
    step = np.linalg.norm(np.diff(geo["ankle"][..., :2], axis=0), axis=-1)  # (T-1, 2)
    held = contact[1:] & contact[:-1]
    report["foot_slide_frac"] = round(float((step[held] > SLIDE_M_PER_FRAME).mean()) if held.any() else 0.0, 4)
    pen = geo["lowest"] < PENETRATION_M
    report["penetration_frac"] = round(float(pen.mean()), 4)
    report["penetration_max_mm"] = round(max(0.0, -float(geo["lowest"].min()) * 1000), 1)
    report["float_frac"] = round(float((geo["sole"][contact] > FLOAT_M).mean()) if contact.any() else 0.0, 4)
    robot = load_robot(motion.robot)
    q = reorder_joints(motion.joint_pos, motion.joint_names, robot.joint_names)
    viol = (q < robot.joint_lower - LIMIT_TOL) | (q > robot.joint_upper + LIMIT_TOL)
    report["joint_limit_violations"] = int(viol.sum())
    report["self_collision_frames"] = int(geo["self_collision"].sum())
    vel = np.diff(q, axis=0) * motion.fps
    acc = np.diff(q, n=2, axis=0) * motion.fps ** 2
    report["max_joint_vel"] = round(float(np.abs(vel).max()), 2)
    report["max_joint_acc"] = round(float(np.abs(acc).max()) if len(acc) else 0.0, 1)
    assert tuple(report) == REPORT_KEYS
    return report
