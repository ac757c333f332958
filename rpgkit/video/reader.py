"""Reading frames from a video file with OpenCV: metadata, frame ranges, clear errors.

Frames come out as RGB ``uint8`` arrays ``(H, W, 3)``, already turned upright when the file carries
rotation metadata (a phone video shot in portrait), because OpenCV's FFmpeg backend applies the
display matrix by default (``CAP_PROP_ORIENTATION_AUTO``). A reader made with ``upright=False`` yields
the frames as stored instead (turning a whole 1080x1920 frame costs more than turning the small crop
the pose model needs); :func:`upright_window` maps a window of the upright image into them.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# FFmpeg prints every decode problem to stderr; rpgkit reports them as one clear error instead.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
import cv2  # noqa: E402

from rpgkit.errors import RpgkitError

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".webm", ".mkv", ".m4v")


class VideoError(RpgkitError):
    """A video that cannot be opened, is truncated, or in which no person was found."""

    def __init__(self, path: object, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path


@dataclass(frozen=True)
class VideoInfo:
    """What the container says about a video. Sizes are of the upright (rotated) frames, in pixels."""

    path: Path
    fps: float
    frame_count: int  # as stored in the container; may be an estimate for some formats (webm)
    width: int
    height: int
    rotation_deg: int  # display rotation in the metadata (0, 90, 180, 270)
    codec: str

    @property
    def duration_s(self) -> float:
        return self.frame_count / self.fps if self.fps > 0 else 0.0


@dataclass(frozen=True)
class FrameRange:
    """Frames ``start, start+stride, ... < end`` (``end=None``: to the end of the video)."""

    start: int = 0
    end: int | None = None
    stride: int = 1

    def indices(self, frame_count: int) -> range:
        end = frame_count if self.end is None else min(self.end, frame_count)
        return range(self.start, end, self.stride)


def _fourcc(code: float) -> str:
    c = int(code)
    s = "".join(chr((c >> (8 * i)) & 0xFF) for i in range(4))
    return s if s.isprintable() and s.strip() else "?"


def _open(path: Path) -> cv2.VideoCapture:
    if not path.is_file():
        raise VideoError(path, "no such file")
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise VideoError(path, f"unsupported video type {path.suffix!r}; expected one of {list(VIDEO_SUFFIXES)}")
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not cap.isOpened():
        raise VideoError(path, "OpenCV/FFmpeg cannot open this file (not a video, or damaged header)")
    return cap


def probe_video(path: str | os.PathLike) -> VideoInfo:
    """Read a video's metadata; raises :class:`VideoError` when the file is missing or unreadable."""
    path = Path(path)
    cap = _open(path)
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        count = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        rot = int(round(cap.get(cv2.CAP_PROP_ORIENTATION_META))) % 360
        codec = _fourcc(cap.get(cv2.CAP_PROP_FOURCC))
        ok, frame = cap.read()
    finally:
        cap.release()
    if not ok or frame is None:
        raise VideoError(path, "the file has a video header but no decodable frame (empty or truncated)")
    if not np.isfinite(fps) or fps <= 0:
        raise VideoError(path, f"field 'fps': expected a positive frame rate, the container says {fps}")
    h, w = frame.shape[:2]  # after auto-rotation: the size the frames really have
    return VideoInfo(path, fps, max(count, 1), int(w), int(h), rot, codec)


# OpenCV's turn for each display rotation (the upright image is the stored one turned clockwise by it)
ROTATE_CODES = {90: cv2.ROTATE_90_CLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_COUNTERCLOCKWISE}


def upright_window(x0: int, y0: int, side: int, stored_size: tuple[int, int], rotation: int) -> tuple[int, int]:
    """Top-left corner, in a stored frame of ``stored_size (w, h)``, of the square window whose top-left
    corner in the upright image is ``(x0, y0)``: the same pixels, turned by ``rotation`` degrees (0, 90,
    180, 270; :data:`ROTATE_CODES` turns the stored window upright)."""
    ws, hs = stored_size
    if rotation == 90:
        return y0, hs - x0 - side
    if rotation == 180:
        return ws - x0 - side, hs - y0 - side
    if rotation == 270:
        return ws - y0 - side, x0
    return x0, y0


class VideoReader:
    """Iterate over the frames of one video within a :class:`FrameRange`.

    Decoding is sequential (``grab`` skips frames between strides without converting them), which is
    far faster than seeking for each frame. Truncation is detected: when the container promised more
    frames than can be decoded, iteration raises :class:`VideoError` unless ``allow_short=True``,
    because a silently shorter clip would shift every later time stamp.
    """

    def __init__(self, path: str | os.PathLike, frames: FrameRange = FrameRange(), allow_short: bool = False,
                 bgr: bool = False, upright: bool = True):
        self.info = probe_video(path)
        if frames.start < 0 or frames.stride < 1 or (frames.end is not None and frames.end <= frames.start):
            raise VideoError(self.info.path, f"bad frame range start={frames.start} end={frames.end} "
                             f"stride={frames.stride}: need 0 <= start < end and stride >= 1")
        if frames.start >= self.info.frame_count:
            raise VideoError(self.info.path, f"--start {frames.start} is past the last frame "
                             f"(the video has {self.info.frame_count} frames)")
        self.frames = frames
        self.allow_short = allow_short
        self.bgr = bgr  # yield OpenCV's BGR frames as decoded (saves a full-frame conversion)
        self.upright = upright  # False: frames as stored, ``info.rotation_deg`` still to be applied
        self.indices = frames.indices(self.info.frame_count)

    def reformatted(self, bgr: bool, upright: bool = True, skip: int = 0) -> VideoReader:
        """The same video and frames in another pixel format (without probing the file again), leaving
        out the first ``skip`` frames (a resumed run)."""
        other = copy.copy(self)
        other.bgr, other.upright = bgr, upright
        if skip > 0:
            other.frames = FrameRange(self.indices[skip], self.frames.end, self.frames.stride)
            other.indices = self.indices[skip:]
        return other

    @property
    def fps(self) -> float:
        """Frame rate of the frames this reader yields (the video's fps divided by the stride)."""
        return self.info.fps / self.frames.stride

    def __len__(self) -> int:
        return len(self.indices)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(frame_index, rgb (H, W, 3) uint8)`` (BGR when the reader was made with ``bgr=True``;
        as stored, not turned upright, with ``upright=False``)."""
        cap = _open(self.info.path)
        try:
            if not self.upright:
                cap.set(cv2.CAP_PROP_ORIENTATION_AUTO, 0)
            if self.frames.start > 0:
                cap.set(cv2.CAP_PROP_POS_FRAMES, self.frames.start)
            i = self.frames.start
            for target in self.indices:
                while i < target:  # skip strided frames without decoding to RGB
                    if not cap.grab():
                        return self._short(i)
                    i += 1
                ok, bgr = cap.read()
                if not ok or bgr is None:
                    return self._short(i)
                i += 1
                yield target, bgr if self.bgr else cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        finally:
            cap.release()

    def _short(self, index: int) -> None:
        # Containers report the frame count from the header; a few frames short is normal for some
        # encoders (B-frames at the end), a large shortfall means the file was cut off.
        missing = self.info.frame_count - index
        if self.allow_short or missing <= max(2, int(0.01 * self.info.frame_count)):
            return None
        raise VideoError(self.info.path, f"truncated: decoding stopped at frame {index} but the container "
                         f"says it has {self.info.frame_count} frames")
