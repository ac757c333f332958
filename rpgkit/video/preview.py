"""Preview video: the fitted skeleton drawn over the frames, beside a 3D view of the world clip.

Left: the video with the detected landmarks (small dots), the tracked subject's box (green) and the
fitted SMPL joints projected back through the assumed camera (the reprojection error is the gap
between the two); frames rejected as someone else are marked LOST. Right: the grounded
world clip from a fixed oblique virtual camera, with a 1 m floor grid, the root's trail, and the feet
in contact marked green. Written with FFmpeg (H.264) from ``imageio-ffmpeg``, atomically.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from rpgkit.human import smpl
from rpgkit.video.camera import PinholeCamera
from rpgkit.video.fit import VideoFit
from rpgkit.video.grounding import FEET
from rpgkit.video.reader import FrameRange, VideoReader

_PARENTS = smpl.PARENTS
_SIDE_COLOR = {"left": (70, 160, 255), "right": (255, 140, 40), "mid": (235, 235, 235)}  # RGB


def _bone_colors() -> list[tuple[int, int, int]]:
    out = []
    for name in smpl.JOINT_NAMES:
        side = "left" if name.startswith("left_") else "right" if name.startswith("right_") else "mid"
        out.append(_SIDE_COLOR[side])
    return out


_COLORS = _bone_colors()


def _draw_skeleton(img: np.ndarray, px: np.ndarray, thickness: int = 3) -> None:
    for k in range(1, len(_PARENTS)):
        a, b = px[_PARENTS[k]], px[k]
        if np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
            cv2.line(img, tuple(int(v) for v in a), tuple(int(v) for v in b), _COLORS[k], thickness, cv2.LINE_AA)
    for p in px:
        if np.all(np.isfinite(p)):
            cv2.circle(img, (int(p[0]), int(p[1])), thickness + 1, (255, 255, 255), -1, cv2.LINE_AA)


class WorldView:
    """A fixed virtual camera looking at the clip from the front-left, slightly above."""

    def __init__(self, joints: np.ndarray, size: int, azimuth_deg: float = 35.0, elevation_deg: float = 18.0):
        self.size = size
        centre = np.array([*np.median(joints[:, 0, :2], axis=0), 0.9])
        extent = max(2.0, float(np.ptp(joints[..., :2].reshape(-1, 2), axis=0).max()) + 1.0)
        az, el = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
        back = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])  # towards the eye
        self.eye = centre + back * (0.6 + 1.0 * extent)
        fwd = -back
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        self.R = np.stack([right, down, fwd])  # camera-from-world
        self.cam = PinholeCamera(size * 1.1, size / 2, size / 2)  # ~48 deg field of view
        self.grid = self._grid(centre, extent)

    def project(self, p_world: np.ndarray) -> np.ndarray:
        return self.cam.project((p_world - self.eye) @ self.R.T)

    def _grid(self, centre: np.ndarray, extent: float) -> list[tuple[np.ndarray, np.ndarray]]:
        lo = np.floor(centre[:2] - 0.75 * extent)
        hi = np.ceil(centre[:2] + 0.75 * extent)
        lines = []
        for x in np.arange(lo[0], hi[0] + 1):
            lines.append((np.array([x, lo[1], 0.0]), np.array([x, hi[1], 0.0])))
        for y in np.arange(lo[1], hi[1] + 1):
            lines.append((np.array([lo[0], y, 0.0]), np.array([hi[0], y, 0.0])))
        return lines

    def render(self, joints: np.ndarray, trail: np.ndarray, contact: np.ndarray) -> np.ndarray:
        img = np.full((self.size, self.size, 3), 28, np.uint8)
        for a, b in self.grid:
            pa, pb = self.project(np.stack([a, b]))
            cv2.line(img, tuple(int(v) for v in pa), tuple(int(v) for v in pb), (70, 70, 70), 1, cv2.LINE_AA)
        if len(trail) > 1:
            floor_trail = trail.copy()
            floor_trail[:, 2] = 0.0
            pts = self.project(floor_trail).astype(np.int32)
            cv2.polylines(img, [pts], False, (200, 200, 90), 2, cv2.LINE_AA)
        _draw_skeleton(img, self.project(joints), 3)
        for foot, (ankle, _) in enumerate(FEET):
            if contact[foot]:
                p = self.project(joints[ankle])
                cv2.circle(img, (int(p[0]), int(p[1])), 9, (60, 220, 60), 2, cv2.LINE_AA)
        return img


def render_preview(fit: VideoFit, video: str | os.PathLike, out: str | os.PathLike, frames: FrameRange,
                   height: int = 540, progress=None) -> Path:
    """Write the side-by-side preview mp4 for a fit of ``video`` over ``frames``. Returns the path."""
    import imageio_ffmpeg

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    reader = VideoReader(video, frames, allow_short=True)
    tr, clip = fit.track, fit.clip
    w0, h0 = tr.image_size
    s = height / h0
    width_left = int(round(w0 * s)) // 2 * 2
    fitted_px = fit.camera.project(fit.grounding.to_camera(clip.joints)) * s
    detected_px = tr.image_xy * s
    view = WorldView(clip.joints, height)
    boxes = None if tr.subject_box is None else tr.subject_box * s  # the tracked subject's box
    kept = fit.identity.kept
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}.", suffix=".mp4")
    os.close(fd)
    writer = imageio_ffmpeg.write_frames(tmp, (width_left + height, height), fps=clip.fps, codec="libx264",
                                         quality=7, macro_block_size=2, pix_fmt_out="yuv420p",
                                         output_params=["-preset", "veryfast"])
    writer.send(None)
    try:
        for t, (i, rgb) in enumerate(reader):
            if t >= clip.num_frames:
                break
            left = cv2.resize(rgb, (width_left, height), interpolation=cv2.INTER_AREA)
            if tr.detected[t]:
                for p in detected_px[t]:
                    cv2.circle(left, (int(p[0]), int(p[1])), 3, (255, 40, 40), -1, cv2.LINE_AA)
            _draw_skeleton(left, fitted_px[t], 2)
            if boxes is not None and np.isfinite(boxes[t]).all():
                x, y, bw, bh = boxes[t]
                cv2.rectangle(left, (int(x), int(y)), (int(x + bw), int(y + bh)), (80, 255, 80), 2, cv2.LINE_AA)
            state = "NOT DETECTED" if not tr.detected[t] else "" if kept[t] else "LOST (rejected)"
            if fit.flipped[t]:
                state += " mirror repaired"
            cv2.putText(left, f"frame {i}  {state}", (10, 24),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
            right = view.render(clip.joints[t], clip.joints[: t + 1, 0], fit.contacts.contact[t])
            cv2.putText(right, f"world (z-up), t = {t / clip.fps:5.2f} s", (10, 24), cv2.FONT_HERSHEY_SIMPLEX,
                        0.6, (255, 255, 255), 1, cv2.LINE_AA)
            writer.send(np.ascontiguousarray(np.concatenate([left, right], axis=1)))
            if progress is not None:
                progress(t + 1, clip.num_frames)
        writer.close()
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        writer.close()
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


def preview_frames(path: str | os.PathLike, indices: list[int]) -> list[np.ndarray]:
    """Read back a few frames of a written preview (RGB), e.g. to save them as PNG and look at them."""
    cap = cv2.VideoCapture(str(path))
    out = []
    try:
        for i in indices:
            cap.set(cv2.CAP_PROP_POS_FRAMES, i)
            ok, bgr = cap.read()
            if ok:
                out.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    finally:
        cap.release()
    return out
