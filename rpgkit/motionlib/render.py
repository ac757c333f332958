"""Kinematic playback of a robot motion on the G1 model: MuJoCo offscreen rendering to MP4/GIF/PNG.

Headless machines need ``MUJOCO_GL=egl`` (set by default here if nothing is set). Poses are written
straight into ``qpos`` (no physics), so the video shows exactly what the clip says.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rpgkit.atomic import atomic_path
from rpgkit.errors import RpgkitError
from rpgkit.motionlib.schema import RobotMotion, reorder_joints

VIDEO_SUFFIXES = (".mp4", ".gif")
SHEET_SUFFIXES = (".png",)


@dataclass(frozen=True)
class RenderConfig:
    """Camera and image settings.

    Attributes:
        width, height: image size [px].
        distance: camera distance from the pelvis [m]; azimuth/elevation [deg] (azimuth 90 looks at
            the robot's left side when it faces +x; 180 looks at its front).
        fps: output frame rate [Hz]; None = the motion's own (frames are resampled by time).
        track: follow the pelvis (tracking camera) rather than a fixed camera.
        shadows: shadows and floor reflection (off by default: about 3x slower with software GL such
            as llvmpipe, which headless CI machines use).
    """

    width: int = 640
    height: int = 480
    distance: float = 3.0
    azimuth: float = 135.0
    elevation: float = -15.0
    fps: float | None = None
    track: bool = True
    shadows: bool = False


def _frames_at(motion: RobotMotion, fps: float) -> np.ndarray:
    """Indices of the motion frames nearest to a ``fps`` time grid over the clip."""
    n = max(int(round(motion.duration * fps)) + 1, 1)
    t = np.arange(n) / fps
    return np.clip(np.round(t * motion.fps).astype(int), 0, motion.num_frames - 1)


def iter_frames(motion: RobotMotion, config: RenderConfig = RenderConfig(),
                frames: np.ndarray | None = None) -> Iterator[np.ndarray]:
    """Yield (H, W, 3) uint8 images of ``motion`` at the given frame indices (default: every frame
    resampled to ``config.fps``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    from rpgkit.robot import load_robot

    robot = load_robot(motion.robot)
    model = robot.mj_model
    model_vis = model.__copy__()
    model_vis.vis.global_.offwidth = max(model.vis.global_.offwidth, config.width)
    model_vis.vis.global_.offheight = max(model.vis.global_.offheight, config.height)
    data = mujoco.MjData(model_vis)
    idx = robot.mj_indices()
    q = reorder_joints(motion.joint_pos, motion.joint_names, robot.joint_names)
    quat = motion.root_quat / np.linalg.norm(motion.root_quat, axis=1, keepdims=True)
    if frames is None:
        frames = _frames_at(motion, config.fps or motion.fps)
    try:
        renderer = mujoco.Renderer(model_vis, config.height, config.width)
    except Exception as exc:  # no GL context: say how to get one
        raise RpgkitError(f"MuJoCo offscreen rendering failed ({exc}); on a headless machine set "
                          "MUJOCO_GL=egl") from None
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING if config.track else mujoco.mjtCamera.mjCAMERA_FREE
    cam.trackbodyid = int(idx.body[0])  # pelvis
    cam.distance, cam.azimuth, cam.elevation = config.distance, config.azimuth, config.elevation
    cam.lookat[:] = motion.root_pos[0]
    try:
        for i in frames:
            data.qpos[:3] = motion.root_pos[i]
            data.qpos[3:7] = quat[i]
            data.qpos[idx.qpos] = q[i]
            mujoco.mj_forward(model_vis, data)
            renderer.update_scene(data, cam)
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = config.shadows
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = config.shadows
            yield renderer.render().copy()
    finally:
        renderer.close()


def render_motion(motion: RobotMotion, path: str | os.PathLike, config: RenderConfig = RenderConfig()) -> Path:
    """Render ``motion`` to ``path`` (.mp4 via imageio-ffmpeg/libx264, or .gif), written atomically."""
    import imageio.v2 as imageio

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in SHEET_SUFFIXES:
        return render_sheet(motion, path, config=config)
    if suffix not in VIDEO_SUFFIXES:
        raise RpgkitError(f"{path}: cannot render to {suffix!r}; valid: {list(VIDEO_SUFFIXES + SHEET_SUFFIXES)}")
    fps = float(config.fps or motion.fps)
    with atomic_path(path) as tmp:
        if suffix == ".mp4":
            writer = imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=8, quality=7)
        else:
            writer = imageio.get_writer(tmp, mode="I", duration=1000.0 / fps, loop=0)
        with writer:
            for image in iter_frames(motion, config):
                writer.append_data(image)
    return path


def save_stills(motion: RobotMotion, out_dir: str | os.PathLike, times: list[float] | np.ndarray,
                config: RenderConfig = RenderConfig()) -> list[Path]:
    """PNG images of the motion at ``times`` [s] into ``out_dir`` (``<skill>_t<time>.png``)."""
    import imageio.v2 as imageio

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    idx = np.clip(np.round(np.asarray(times) * motion.fps).astype(int), 0, motion.num_frames - 1)
    paths = []
    for i, image in zip(idx, iter_frames(motion, config, frames=idx), strict=True):
        p = out / f"{motion.skill or 'motion'}_t{i / motion.fps:05.2f}.png"
        imageio.imwrite(p, image)
        paths.append(p)
    return paths


def render_sheet(motion: RobotMotion, path: str | os.PathLike, num: int = 8, cols: int = 4,
                 config: RenderConfig = RenderConfig(width=320, height=240)) -> Path:
    """One PNG with ``num`` evenly spaced frames of the clip in a grid, each stamped with its time."""
    import imageio.v2 as imageio

    path = Path(path)
    idx = np.linspace(0, motion.num_frames - 1, num).round().astype(int)
    tiles = []
    for i, image in zip(idx, iter_frames(motion, config, frames=idx), strict=True):
        tiles.append(_stamp(image, f"t={i / motion.fps:.2f}s"))
    rows = -(-num // cols)
    blank = np.zeros_like(tiles[0])
    tiles += [blank] * (rows * cols - num)
    sheet = np.concatenate([np.concatenate(tiles[r * cols:(r + 1) * cols], axis=1) for r in range(rows)], axis=0)
    with atomic_path(path) as tmp:
        imageio.imwrite(tmp, sheet, format="png")
    return path


def _stamp(image: np.ndarray, text: str) -> np.ndarray:
    try:
        import cv2
    except ImportError:  # the label is a convenience
        return image
    image = np.ascontiguousarray(image)
    cv2.putText(image, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
    return image
