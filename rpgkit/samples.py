"""Motions the project makes itself (no third-party data): a keyframed G1 punch for the demo and tests.

The punch is authored in joint space on the 23-DOF G1: a guard stance, a right straight punch, a
recovery, a left punch and back to guard, with the root still and the feet planted. Keyframes are
joined by a C2-continuous quintic blend so velocities and accelerations are smooth.
"""

from __future__ import annotations

import mujoco
import numpy as np

from rpgkit.motionlib import RobotMotion
from rpgkit.robot import load_robot

# (time [s], {joint: angle [rad]}) on top of the ASAP default pose. On the G1 the forearm is at right
# angles to the upper arm at elbow = 0 and the arm is straight near elbow = +pi/2 (found by FK).
_GUARD = {
    "left_shoulder_pitch_joint": -0.7, "left_shoulder_roll_joint": 0.2, "left_elbow_joint": -0.6,
    "right_shoulder_pitch_joint": -0.7, "right_shoulder_roll_joint": -0.2, "right_elbow_joint": -0.6,
    "waist_yaw_joint": 0.0,
}
_RIGHT_PUNCH = {
    **_GUARD, "right_shoulder_pitch_joint": -1.55, "right_shoulder_roll_joint": 0.1, "right_elbow_joint": 1.5,
    "waist_yaw_joint": 0.35,
}
_LEFT_PUNCH = {
    **_GUARD, "left_shoulder_pitch_joint": -1.55, "left_shoulder_roll_joint": -0.1, "left_elbow_joint": 1.5,
    "waist_yaw_joint": -0.35,
}
PUNCH_KEYFRAMES: tuple[tuple[float, dict[str, float]], ...] = (
    (0.0, {}),
    (0.6, _GUARD),
    (0.9, _GUARD),
    (1.15, _RIGHT_PUNCH),
    (1.5, _GUARD),
    (1.9, _GUARD),
    (2.15, _LEFT_PUNCH),
    (2.5, _GUARD),
    (3.0, {}),
)


def _quintic(s: np.ndarray) -> np.ndarray:
    return s**3 * (10 - 15 * s + 6 * s**2)


def keyframed_motion(keyframes, fps: float = 30.0, skill: str = "punch", variant: str = "g1_23dof") -> RobotMotion:
    """Blend joint-space keyframes (time, {joint: offset from default}) into a RobotMotion with FK bodies."""
    robot = load_robot(variant)
    times = np.array([k[0] for k in keyframes])
    poses = np.tile(robot.default_joint_pos, (len(keyframes), 1))
    for i, (_, joints) in enumerate(keyframes):
        for name, value in joints.items():
            poses[i, robot.joint_index(name)] = value
    t = np.arange(int(round(times[-1] * fps)) + 1) / fps
    seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    s = _quintic((t - times[seg]) / (times[seg + 1] - times[seg]))
    joint_pos = poses[seg] + s[:, None] * (poses[seg + 1] - poses[seg])
    joint_pos = np.clip(joint_pos, robot.joint_lower, robot.joint_upper)
    root_pos, root_quat, joint_pos = _balance_on_planted_feet(robot, joint_pos)
    T = len(t)
    return RobotMotion(fps=fps, robot=variant, joint_names=robot.joint_names, joint_pos=joint_pos,
                       root_pos=root_pos, root_quat=root_quat, contact=np.ones((T, 2)), skill=skill,
                       source="rpgkit keyframed sample").with_bodies()


def _balance_on_planted_feet(robot, joint_pos: np.ndarray, iters: int = 4):
    """Keep the whole-body CoM over the feet while the arms move, with both feet planted.

    Moving the arms forward shifts the CoM by several cm, which tips a PD-held robot onto its toes.
    Per frame, both ankle pitches get the offset that puts the CoM back at its frame-0 x (solved by
    secant steps), and the root pose is recomputed from the planted left foot so neither foot moves.
    Returns (root_pos (T,3), root_quat (T,4) wxyz, joint_pos (T,J)).
    """
    from scipy.spatial.transform import Rotation

    from rpgkit.robot.model import FOOT_SPHERE_RADIUS

    m = robot.mj_model
    d = mujoco.MjData(m)
    idx = robot.mj_indices()
    foot = idx.foot_body[0]
    ankles = [robot.joint_index("left_ankle_pitch_joint"), robot.joint_index("right_ankle_pitch_joint")]

    def root_and_com(q):
        # FK with the root at the origin gives the foot pose and CoM in the root frame.
        d.qpos[:] = 0
        d.qpos[3] = 1.0
        d.qpos[idx.qpos] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        r_foot = Rotation.from_quat(d.xquat[foot], scalar_first=True)
        r_root = r_foot_w * r_foot.inv()
        p_root = p_foot_w - r_root.apply(d.xpos[foot])
        return p_root, r_root, p_root + r_root.apply(d.subtree_com[1])

    # World pose of the planted foot: flat, sole on z = 0, as in the default pose.
    d.qpos[:] = 0
    d.qpos[3] = 1.0
    d.qpos[idx.qpos] = joint_pos[0]
    mujoco.mj_kinematics(m, d)
    r_foot_w = Rotation.from_quat(d.xquat[foot], scalar_first=True)
    p_foot_w = d.xpos[foot] - d.xpos[1]
    p_foot_w[2] = 0.03 + FOOT_SPHERE_RADIUS  # contact points sit 3 cm below the ankle-roll frame
    target_x = root_and_com(joint_pos[0])[2][0]

    T = len(joint_pos)
    out_q = joint_pos.copy()
    root_pos = np.empty((T, 3))
    root_quat = np.empty((T, 4))
    for t in range(T):
        q = joint_pos[t].copy()
        deltas, errors = [0.0, 0.05], []
        for k in range(iters + 2):
            q[ankles] = joint_pos[t, ankles] + deltas[k]
            errors.append(root_and_com(q)[2][0] - target_x)
            if k >= 1:
                slope = (errors[k] - errors[k - 1]) / (deltas[k] - deltas[k - 1] + 1e-12)
                if abs(errors[k]) < 1e-5 or abs(slope) < 1e-9:
                    break
                deltas.append(deltas[k] - errors[k] / slope)
        q[ankles] = np.clip(q[ankles], robot.joint_lower[ankles], robot.joint_upper[ankles])
        p_root, r_root, _ = root_and_com(q)
        out_q[t] = q
        root_pos[t] = p_root
        root_quat[t] = r_root.as_quat(scalar_first=True)
    return root_pos, root_quat, out_q


def punch_sample() -> RobotMotion:
    """The demo's keyframed double punch (3 s at 30 fps)."""
    return keyframed_motion(PUNCH_KEYFRAMES, skill="punch")


# --- A keyframed human (SMPL-24) punch, for the video -> retarget part of the demo -------------------
# Bone directions in the SMPL body frame (x = the person's left, y = up, z = forward), per keyframe.
_DOWN = (0.0, -1.0, 0.0)


def _arm(side: int, upper, fore):
    """side +1 = left, -1 = right; vectors given for the left arm and mirrored in x for the right."""
    m = np.array([side, 1.0, 1.0])
    return np.asarray(upper) * m, np.asarray(fore) * m


_H_REST = {"l": _arm(1, (0.25, -0.97, 0.0), (0.2, -0.98, 0.1)), "r": _arm(-1, (0.25, -0.97, 0.0), (0.2, -0.98, 0.1)),
           "twist": 0.0}
_H_GUARD = {"l": _arm(1, (0.3, -0.7, 0.6), (-0.25, 0.8, 0.45)), "r": _arm(-1, (0.3, -0.7, 0.6), (-0.25, 0.8, 0.45)),
            "twist": 0.0}
_H_RPUNCH = {**_H_GUARD, "r": _arm(-1, (-0.15, 0.0, 1.0), (-0.15, 0.02, 1.0)), "twist": 0.35}
_H_LPUNCH = {**_H_GUARD, "l": _arm(1, (-0.15, 0.0, 1.0), (-0.15, 0.02, 1.0)), "twist": -0.35}
HUMAN_PUNCH_KEYFRAMES = ((0.0, _H_REST), (0.6, _H_GUARD), (0.9, _H_GUARD), (1.15, _H_RPUNCH), (1.5, _H_GUARD),
                         (1.9, _H_GUARD), (2.15, _H_LPUNCH), (2.5, _H_GUARD), (3.0, _H_REST))


def _align(a: np.ndarray, b: np.ndarray):
    """The smallest rotation taking unit vector a to unit vector b."""
    from scipy.spatial.transform import Rotation

    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-9:
        return Rotation.identity()
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c))


def human_punch_sample(fps: float = 30.0, height: float = 1.70):
    """A keyframed SMPL-24 double punch (3 s): a human clip in rpgkit's format, feet on z = 0, facing -y.

    Authored as bone directions per keyframe (blended, renormalised); each arm bone's global rotation
    is the smallest rotation from its rest direction, so twist is zero; the spine twists about the up
    axis for the punches. Poses are SMPL axis-angle (AMASS convention: the root carries y-up -> z-up).
    """
    from scipy.spatial.transform import Rotation

    from rpgkit.human import HumanClip, smpl

    offsets = smpl.builtin_offsets(height=height)
    bone = offsets[1:] @ smpl.ZUP_FROM_SMPL  # rest bones in the SMPL model frame
    J = {n: i for i, n in enumerate(smpl.JOINT_NAMES)}
    times = np.array([k[0] for k in HUMAN_PUNCH_KEYFRAMES])
    t = np.arange(int(round(times[-1] * fps)) + 1) / fps
    seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    s = _quintic((t - times[seg]) / (times[seg + 1] - times[seg]))
    T = len(t)
    poses = np.zeros((T, 24, 3))
    root = Rotation.from_euler("x", 90, degrees=True)  # SMPL y-up -> world z-up
    for f in range(T):
        k0, k1 = HUMAN_PUNCH_KEYFRAMES[seg[f]][1], HUMAN_PUNCH_KEYFRAMES[seg[f] + 1][1]
        w = s[f]
        glob = {n: Rotation.identity() for n in smpl.JOINT_NAMES}
        twist = (1 - w) * k0["twist"] + w * k1["twist"]
        spine = Rotation.from_euler("y", twist / 3)
        glob["spine1"], glob["spine2"], glob["spine3"] = spine, spine * spine, spine * spine * spine
        for n in ("neck", "head", "left_collar", "right_collar"):
            glob[n] = glob["spine3"]
        for side, key in (("left", "l"), ("right", "r")):
            upper = (1 - w) * k0[key][0] + w * k1[key][0]
            fore = (1 - w) * k0[key][1] + w * k1[key][1]
            # Directions are given in the chest frame, so they turn with the spine twist.
            glob[f"{side}_shoulder"] = glob["spine3"] * _align(bone[J[f"{side}_elbow"] - 1], upper)
            glob[f"{side}_elbow"] = glob["spine3"] * _align(bone[J[f"{side}_wrist"] - 1], fore)
            glob[f"{side}_wrist"] = glob[f"{side}_elbow"]
            glob[f"{side}_hand"] = glob[f"{side}_elbow"]
        for k, name in enumerate(smpl.JOINT_NAMES):
            parent = smpl.PARENTS[k]
            local = glob[name] if parent < 0 else glob[smpl.JOINT_NAMES[parent]].inv() * glob[name]
            poses[f, k] = (root * local).as_rotvec() if parent < 0 else local.as_rotvec()
    trans = np.zeros((T, 3))
    joints = smpl.smpl_fk(poses, trans, offsets)
    lift = -joints[:, [J["left_foot"], J["right_foot"]], 2].min() + 0.02  # SMPL foot joint ~2 cm above the sole
    trans[:, 2] += lift
    joints[..., 2] += lift
    return HumanClip(fps=fps, joint_names=smpl.JOINT_NAMES, joints=joints, poses=poses.reshape(T, 72), trans=trans,
                     betas=np.zeros(10), source="rpgkit keyframed human punch sample")
