"""Landmark tracks with known ground truth: an SMPL joint clip seen by a virtual pinhole camera.

Used to test and measure the fitting stage without a pose model: the BlazePose landmarks that MediaPipe
would ideally report are placed on the SMPL joints (hips, knees, ankles, shoulders, elbows, wrists) and
consistently with :mod:`rpgkit.video.landmarks` for the rest (ears above the head joint, toes ahead of
the ankle, knuckles beyond the wrist), then expressed the way MediaPipe does: world landmarks hip-centred
in camera axes (metres) and image landmarks in pixels.
"""

from __future__ import annotations

import numpy as np

from rpgkit.human import smpl
from rpgkit.video.camera import PinholeCamera
from rpgkit.video.landmarks import _FOOT_FRACTION, _HAND_FRACTION, _HEAD_EAR_WEIGHT, _TORSO_FRACTION
from rpgkit.video.pose import LM, LandmarkTrack

_J = {n: i for i, n in enumerate(smpl.JOINT_NAMES)}


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def landmarks_from_smpl_joints(joints: np.ndarray) -> np.ndarray:
    """``joints (T, 24, 3)`` world (z-up) -> plausible BlazePose landmarks ``(T, 33, 3)`` in the same frame."""
    T = joints.shape[0]
    lm = np.zeros((T, 33, 3))
    for side in ("left", "right"):
        for j in ("hip", "knee", "ankle", "shoulder", "elbow", "wrist"):
            lm[:, LM[f"{side}_{j}"]] = joints[:, _J[f"{side}_{j}"]]
    left = _unit(joints[:, _J["left_hip"]] - joints[:, _J["right_hip"]])
    H = 0.5 * (joints[:, _J["left_hip"]] + joints[:, _J["right_hip"]])
    S = 0.5 * (joints[:, _J["left_shoulder"]] + joints[:, _J["right_shoulder"]])
    up = _unit(S - H)
    fwd = _unit(np.cross(left, up))  # SMPL faces +z in its frame: left x up = forward
    neck = H + _TORSO_FRACTION["neck"] * (S - H)
    ear_mid = (joints[:, _J["head"]] - (1 - _HEAD_EAR_WEIGHT) * neck) / _HEAD_EAR_WEIGHT
    lm[:, LM["left_ear"]] = ear_mid + 0.07 * left
    lm[:, LM["right_ear"]] = ear_mid - 0.07 * left
    face = ear_mid + 0.09 * fwd
    for name, dx, dz in (("nose", 0.0, -0.02), ("left_eye_inner", 0.015, 0.01), ("left_eye", 0.03, 0.01),
                         ("left_eye_outer", 0.045, 0.01), ("right_eye_inner", -0.015, 0.01),
                         ("right_eye", -0.03, 0.01), ("right_eye_outer", -0.045, 0.01),
                         ("mouth_left", 0.025, -0.05), ("mouth_right", -0.025, -0.05)):
        lm[:, LM[name]] = face + dx * left + dz * up
    for side in ("left", "right"):
        ankle, foot = joints[:, _J[f"{side}_ankle"]], joints[:, _J[f"{side}_foot"]]
        toe = ankle + (foot - ankle) / _FOOT_FRACTION
        lm[:, LM[f"{side}_foot_index"]] = toe
        lm[:, LM[f"{side}_heel"]] = ankle - 0.06 * _unit(toe - ankle) - np.array([0, 0, 0.05])
        wrist, hand = joints[:, _J[f"{side}_wrist"]], joints[:, _J[f"{side}_hand"]]
        knuckles = wrist + (hand - wrist) / _HAND_FRACTION
        across = _unit(np.cross(_unit(knuckles - wrist), up)) * 0.035
        lm[:, LM[f"{side}_index"]] = knuckles + across
        lm[:, LM[f"{side}_pinky"]] = knuckles - across
        lm[:, LM[f"{side}_thumb"]] = wrist + 0.5 * (knuckles - wrist) + 1.5 * across
    return lm


def camera_looking_at(target: np.ndarray, distance: float, height: float, azimuth_deg: float = 0.0):
    """Camera-from-world rotation (3, 3) and camera position (3,) for a camera ``distance`` m in front of
    ``target`` (along world +x turned by ``azimuth_deg``) at ``height`` m, looking at the target."""
    az = np.deg2rad(azimuth_deg)
    eye = np.asarray(target, dtype=float) + np.array([distance * np.cos(az), distance * np.sin(az), 0.0])
    eye[2] = height
    fwd = _unit(np.asarray(target, dtype=float) - eye)
    right = _unit(np.cross(fwd, [0.0, 0.0, 1.0]))
    down = np.cross(fwd, right)
    return np.stack([right, down, fwd]), eye


def synthetic_track(joints_world: np.ndarray, fps: float, cam: PinholeCamera, R_cw: np.ndarray, eye: np.ndarray,
                    image_size: tuple[int, int], noise_px: float = 0.0, noise_m: float = 0.0,
                    seed: int = 0) -> LandmarkTrack:
    """What an ideal pose model reports for ``joints_world (T, 24, 3)`` seen from camera (R_cw, eye)."""
    rng = np.random.default_rng(seed)
    lm_w = landmarks_from_smpl_joints(joints_world)
    lm_c = (lm_w - eye) @ R_cw.T
    image = cam.project(lm_c) + noise_px * rng.standard_normal(lm_c.shape[:-1] + (2,))
    hips = 0.5 * (lm_c[:, LM["left_hip"]] + lm_c[:, LM["right_hip"]])
    world = lm_c - hips[:, None] + noise_m * rng.standard_normal(lm_c.shape)
    T = joints_world.shape[0]
    return LandmarkTrack(image, world, np.ones((T, 33)), np.ones(T, bool), np.arange(T), float(fps),
                         image_size, "synthetic")


def aligned_joint_error(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-joint error (T, J) [m] after one rotation about z plus one translation for the whole clip.

    A monocular fit fixes heading and origin by convention, so they are aligned away; everything that
    varies over time (root trajectory, jumps, poses) still counts.
    """
    A, B = pred.reshape(-1, 3), truth.reshape(-1, 3)
    ma, mb = A.mean(axis=0), B.mean(axis=0)
    U, _, Vt = np.linalg.svd((A - ma)[:, :2].T @ (B - mb)[:, :2])
    D = np.diag([1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    Rz = Vt.T @ D @ U.T
    A2 = A - ma
    A2[:, :2] = A2[:, :2] @ Rz.T
    return np.linalg.norm(A2 + mb - B, axis=-1).reshape(truth.shape[:2])
