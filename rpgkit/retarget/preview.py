"""Retarget previews: the human skeleton beside the G1, rendered offscreen by MuJoCo (MUJOCO_GL=egl)."""

from __future__ import annotations

import os

# MuJoCo picks its GL backend when first imported; headless machines need EGL. Only a default.
os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from rpgkit.atomic import atomic_path
from rpgkit.human.clip import HumanClip
from rpgkit.human.smpl import JOINT_NAMES, PARENTS
from rpgkit.motionlib.schema import RobotMotion, reorder_joints
from rpgkit.robot import load_robot

_OFF_FLAGS = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX)
_BONES = [(JOINT_NAMES[p], JOINT_NAMES[k]) for k, p in enumerate(PARENTS) if p >= 0]


def human_bones(clip: HumanClip) -> list[tuple[int, int]]:
    """Index pairs of the clip's joints that form SMPL bones (skipping joints the clip lacks)."""
    names = clip.joint_names
    out = []
    for a, b in _BONES:
        if b not in names:
            continue
        while a not in names and a != "pelvis":
            a = JOINT_NAMES[PARENTS[JOINT_NAMES.index(a)]]
        if a in names:
            out.append((names.index(a), names.index(b)))
    return out


def _add_capsule(scene: mujoco.MjvScene, a: np.ndarray, b: np.ndarray, radius: float, rgba) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.zeros(9),
                        np.asarray(rgba, dtype=np.float32))
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, np.asarray(a, float), np.asarray(b, float))
    scene.ngeom += 1


def _add_sphere(scene: mujoco.MjvScene, p: np.ndarray, radius: float, rgba) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0, 0]),
                        np.asarray(p, float), np.eye(3).reshape(-1), np.asarray(rgba, dtype=np.float32))
    scene.ngeom += 1


def render_frames(motion: RobotMotion, human: HumanClip | None = None, frames: list[int] | None = None,
                  width: int = 960, height: int = 540, side_offset: float = 1.2, targets: np.ndarray | None = None):
    """Yield RGB frames (H, W, 3) uint8: robot at its pose, the human (ground-aligned, ``side_offset``
    metres to the robot's side, at the same depth from the camera), optional IK targets as small spheres."""
    robot = load_robot(motion.robot)
    m = robot.mj_model
    d = mujoco.MjData(m)
    idx = robot.mj_indices()
    q = reorder_joints(motion.joint_pos, motion.joint_names, robot.joint_names)
    renderer = mujoco.Renderer(m, height=height, width=width)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.elevation, cam.azimuth = 3.4, -20.0, 90.0 + 30.0
    az = np.radians(cam.azimuth)
    side = side_offset * np.array([np.sin(az), -np.cos(az), 0.0])  # screen-right, level with the robot
    bones = human_bones(human) if human is not None else []
    hj = None
    if human is not None:
        hj = human.joints.copy()
        ground = np.percentile(hj[..., 2].min(axis=1), 2)
        hj[..., 2] -= ground
        hj[..., :2] += side[:2] + motion.root_pos[0, :2] - hj[0, 0, :2]
    T = motion.num_frames
    for t in frames if frames is not None else range(T):
        d.qpos[:3], d.qpos[3:7], d.qpos[idx.qpos] = motion.root_pos[t], motion.root_quat[t], q[t]
        mujoco.mj_forward(m, d)
        cam.lookat[:] = [*(motion.root_pos[t, :2] + 0.5 * side[:2] * (hj is not None)), 0.55]
        renderer.update_scene(d, cam)
        for flag in _OFF_FLAGS:  # software GL (llvmpipe) renders 3-4x faster without these passes
            renderer.scene.flags[flag] = 0
        if hj is not None and t < len(hj):
            for a, b in bones:
                _add_capsule(renderer.scene, hj[t, a], hj[t, b], 0.025, (0.95, 0.6, 0.2, 1.0))
            for p in hj[t]:
                _add_sphere(renderer.scene, p, 0.035, (0.9, 0.3, 0.1, 1.0))
        if targets is not None and t < len(targets):
            for p in targets[t]:
                _add_sphere(renderer.scene, p, 0.02, (0.1, 0.9, 0.3, 0.8))
        yield renderer.render()
    renderer.close()


def write_preview(path: str | Path, motion: RobotMotion, human: HumanClip | None = None,
                  targets: np.ndarray | None = None, width: int = 640, height: int = 360,
                  max_frames: int = 450) -> Path:
    """Write an mp4 (or a .png of frame 0) of the robot beside the human; atomic.

    Long clips are rendered every ``stride``-th frame (at ``fps / stride``) so at most ``max_frames``
    frames are drawn: software rendering costs ~0.1-0.4 s a frame on a CPU machine.
    """
    import imageio.v2 as imageio

    path = Path(path)
    with atomic_path(path) as tmp:
        if path.suffix.lower() == ".png":
            frame = next(render_frames(motion, human, [0], width, height, targets=targets))
            imageio.imwrite(tmp, frame)
        else:
            stride = max(1, -(-motion.num_frames // max_frames))
            frames = list(range(0, motion.num_frames, stride))
            with imageio.get_writer(tmp, fps=motion.fps / stride, macro_block_size=8) as w:
                for frame in render_frames(motion, human, frames, width, height, targets=targets):
                    w.append_data(frame)
    return path
