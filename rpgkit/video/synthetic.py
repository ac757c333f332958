"""Landmark tracks with known ground truth: an SMPL joint clip seen by a virtual pinhole camera.

Used to test and measure the fitting stage without a pose model: the BlazePose landmarks that MediaPipe
would ideally report are placed on the SMPL joints (hips, knees, ankles, shoulders, elbows, wrists) and
consistently with :mod:`rpgkit.video.landmarks` for the rest (ears above the head joint, toes ahead of
the ankle, knuckles beyond the wrist), then expressed the way MediaPipe does: world landmarks hip-centred
in camera axes (metres) and image landmarks in pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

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


# --- a rendered mannequin, for a pose model to look at -------------------------------------------------


@dataclass(frozen=True)
class Palette:
    """Colours (RGBA in [0, 1]) of one mannequin, so a tracker can tell two of them apart."""

    skin: tuple = (0.87, 0.7, 0.58, 1)
    shirt: tuple = (0.2, 0.35, 0.7, 1)
    pants: tuple = (0.25, 0.25, 0.3, 1)
    shoe: tuple = (0.1, 0.1, 0.1, 1)
    hair: tuple = (0.15, 0.1, 0.05, 1)


SUBJECT_PALETTE = Palette()  # blue shirt, dark trousers
PASSER_PALETTE = Palette(skin=(0.62, 0.45, 0.33, 1), shirt=(0.8, 0.2, 0.15, 1), pants=(0.75, 0.68, 0.5, 1),
                         shoe=(0.9, 0.9, 0.9, 1), hair=(0.05, 0.05, 0.05, 1))  # red shirt, khaki trousers


def _limb_style(name: str, pal: Palette = SUBJECT_PALETTE) -> tuple[float, tuple]:
    """Capsule radius [m] and colour of the bone that ends at joint ``name``."""
    table = (("left_hip", 0.085, pal.pants), ("right_hip", 0.085, pal.pants), ("knee", 0.07, pal.pants),
             ("ankle", 0.05, pal.pants), ("foot", 0.045, pal.shoe), ("spine", 0.13, pal.shirt),
             ("neck", 0.05, pal.skin), ("collar", 0.07, pal.shirt), ("head", 0.05, pal.skin),
             ("shoulder", 0.06, pal.shirt), ("elbow", 0.05, pal.shirt), ("wrist", 0.04, pal.skin),
             ("hand", 0.035, pal.skin))
    for key, radius, rgba in table:
        if key in name:
            return radius, rgba
    return 0.05, pal.shirt


@dataclass(frozen=True)
class MannequinView:
    """The fixed camera of :func:`render_mannequin_video` (MuJoCo free-camera angles, degrees)."""

    lookat: np.ndarray  # (3,) world point the camera looks at [m]
    distance: float  # [m]
    azimuth_deg: float
    elevation_deg: float  # negative: looking down
    fovy_deg: float
    size: tuple[int, int]  # (width, height) px

    @classmethod
    def facing(cls, joints: np.ndarray, size: tuple[int, int] = (1280, 720), distance: float = 4.5,
               azimuth_offset_deg: float = 20.0, elevation_deg: float = -8.0, fovy_deg: float = 45.0):
        """A camera in front of ``joints (T, 24, 3)``'s first frame, aimed at its median pelvis."""
        c = np.median(joints[:, 0], axis=0)
        left0 = joints[0, _J["left_hip"]] - joints[0, _J["right_hip"]]
        fwd0 = _unit(np.cross(left0, [0.0, 0.0, 1.0]))
        az = float(np.degrees(np.arctan2(-fwd0[1], -fwd0[0])) + azimuth_offset_deg)
        return cls(np.array([c[0], c[1], 0.9]), distance, az, elevation_deg, fovy_deg, size)

    @property
    def _view_dir(self) -> np.ndarray:  # from the eye towards ``lookat``
        az, el = np.deg2rad(self.azimuth_deg), np.deg2rad(self.elevation_deg)
        return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])

    @property
    def eye(self) -> np.ndarray:
        return self.lookat - self.distance * self._view_dir

    @property
    def camera_from_world(self) -> np.ndarray:
        """(3, 3) rows: image right, image down, viewing direction (the pinhole convention)."""
        fwd = self._view_dir
        right = _unit(np.cross(fwd, [0.0, 0.0, 1.0]))
        return np.stack([right, np.cross(fwd, right), fwd])

    @property
    def intrinsics(self) -> PinholeCamera:
        w, h = self.size
        return PinholeCamera(float((h / 2.0) / np.tan(np.deg2rad(self.fovy_deg) / 2.0)), w / 2.0, h / 2.0)

    def project(self, p_world: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` -> pixels ``(..., 2)``."""
        return self.intrinsics.project((np.asarray(p_world) - self.eye) @ self.camera_from_world.T)


def walking_joints(num_frames: int, fps: float, start: np.ndarray, end: np.ndarray, height: float = 1.75,
                   cadence_hz: float = 0.9) -> np.ndarray:
    """A procedural walker (T, 24, 3) going in a straight line from ``start`` to ``end`` (x, y) [m]: hips,
    knees and arms swing at ``cadence_hz`` strides per second, facing the direction of travel, the lower
    sole on z = 0. Not mocap, but a person-shaped figure in motion for a pose model to see."""
    from scipy.spatial.transform import Rotation

    t = np.arange(num_frames) / fps
    s = np.clip(t / max(t[-1], 1e-9), 0.0, 1.0)
    start, end = np.asarray(start, float), np.asarray(end, float)
    d = _unit(end - start)
    heading = np.arctan2(d[0], -d[1])  # the rest body faces -y; Rz(heading) turns it to d
    phase = 2 * np.pi * cadence_hz * t
    poses = np.zeros((num_frames, 24, 3))
    root = Rotation.from_euler("z", heading) * Rotation.from_euler("x", np.pi / 2)
    poses[:, 0] = root.as_rotvec()
    for side, sign in (("left", 1.0), ("right", -1.0)):
        swing = sign * np.sin(phase)
        poses[:, _J[f"{side}_hip"], 0] = -0.35 * swing  # negative x: thigh forward
        poses[:, _J[f"{side}_knee"], 0] = 0.15 + 0.5 * np.clip(np.sin(phase * sign + 1.2), 0.0, None)
        down = Rotation.from_euler("z", -1.25 * sign)  # arms from the T-pose down to the sides
        arm = Rotation.from_euler("x", 0.35 * swing[:, None]) * down  # opposite to the leg
        poses[:, _J[f"{side}_shoulder"]] = arm.as_rotvec()
        poses[:, _J[f"{side}_elbow"], 1] = -0.3 * sign
    trans = np.zeros((num_frames, 3))
    trans[:, :2] = start[None, :2] + s[:, None] * (end - start)[None, :2]
    off = smpl.builtin_offsets(height)
    joints = smpl.smpl_fk(poses, trans, off)
    from rpgkit.video.grounding import sole_heights

    joints[..., 2] -= sole_heights(joints, off).min(axis=1)[:, None]
    return joints


_SCENE_XML = """<mujoco><visual><global offwidth="{w}" offheight="{h}" fovy="{fovy}"/>
<rgba haze="0.7 0.75 0.8 1"/><headlight ambient="0.4 0.4 0.4" diffuse="0.5 0.5 0.5"/></visual>
<asset><texture name="grid" type="2d" builtin="checker" rgb1="0.55 0.45 0.35" rgb2="0.5 0.4 0.3" width="512"
 height="512"/><material name="floor" texture="grid" texrepeat="8 8"/>
<texture type="skybox" builtin="gradient" rgb1="0.75 0.78 0.8" rgb2="0.55 0.58 0.6" width="256" height="256"/>
</asset><worldbody><light pos="2 -2 4" dir="-0.5 0.5 -1" diffuse="0.6 0.6 0.6"/>
<geom type="plane" size="20 20 0.1" material="floor"/></worldbody></mujoco>"""


def render_mannequin_video(joints: np.ndarray, fps: float, path, size: tuple[int, int] = (1280, 720),
                           distance: float = 4.5, azimuth_offset_deg: float = 20.0, elevation_deg: float = -8.0,
                           fovy_deg: float = 45.0, progress=None,
                           others: Sequence[tuple[np.ndarray, Palette]] = ()) -> PinholeCamera:
    """Render a capsule mannequin (shirt, trousers, shoes, a face) playing ``joints (T, 24, 3)`` (world,
    z-up, feet on z = 0) with MuJoCo offscreen, from a fixed camera in front of the first frame
    (:meth:`MannequinView.facing`), into an mp4 at ``path``. ``others`` adds more people, each a joint
    track of the same length with its own colours (e.g. someone walking past). Returns the camera's true
    intrinsics (``fovy_deg`` vertical field of view).

    Needs an OpenGL backend (``MUJOCO_GL=egl`` headless).
    """
    import cv2
    import mujoco

    w, h = size
    view = MannequinView.facing(joints, size, distance, azimuth_offset_deg, elevation_deg, fovy_deg)
    model = mujoco.MjModel.from_xml_string(_SCENE_XML.format(w=w, h=h, fovy=fovy_deg))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, h, w)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = view.lookat
    cam.distance, cam.elevation, cam.azimuth = view.distance, view.elevation_deg, view.azimuth_deg
    figures = [(joints, SUBJECT_PALETTE), *others]
    for extra, _ in others:
        if extra.shape != joints.shape:
            raise ValueError(f"every figure needs joints of shape {joints.shape}, got {extra.shape}")
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
    try:
        for t in range(len(joints)):
            renderer.update_scene(data, cam)
            scn = renderer.scene
            scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            for track, pal in figures:
                _add_figure(scn, track[t], pal)
            writer.write(cv2.cvtColor(renderer.render(), cv2.COLOR_RGB2BGR))
            if progress is not None:
                progress(t + 1, len(joints))
    finally:
        writer.release()
        renderer.close()
    return view.intrinsics


def _add_figure(scn, j: np.ndarray, pal: Palette) -> None:
    """Capsules along the 23 bones plus a head with hair, eyes and a nose, into a MuJoCo scene."""
    import mujoco

    def add(typ, size3, pos, rgba):
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, typ, np.asarray(size3, float), np.asarray(pos, float), np.eye(3).reshape(-1),
                            np.asarray(rgba, np.float32))
        scn.ngeom += 1
        return g

    for k in range(1, 24):
        radius, rgba = _limb_style(smpl.JOINT_NAMES[k], pal)
        g = add(mujoco.mjtGeom.mjGEOM_CAPSULE, [radius, 0, 0], np.zeros(3), rgba)
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, j[smpl.PARENTS[k]].astype(float),
                             j[k].astype(float))
    left = _unit(j[_J["left_hip"]] - j[_J["right_hip"]])
    up = _unit(j[_J["neck"]] - j[_J["pelvis"]])
    fwd = _unit(np.cross(left, up))
    head = j[_J["head"]] + 0.09 * up + 0.02 * fwd
    sphere = mujoco.mjtGeom.mjGEOM_SPHERE
    add(sphere, [0.11, 0, 0], head, pal.skin)
    add(sphere, [0.112, 0, 0], head + 0.012 * up - 0.012 * fwd, pal.hair)
    for s in (1.0, -1.0):
        add(sphere, [0.014, 0, 0], head + 0.09 * fwd + 0.035 * s * left + 0.02 * up, (0.05, 0.05, 0.05, 1))
    add(sphere, [0.02, 0, 0], head + 0.1 * fwd - 0.01 * up, (0.8, 0.6, 0.5, 1))  # nose
