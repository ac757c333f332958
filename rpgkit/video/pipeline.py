"""``rpgkit video`` end to end: decode -> pose backend -> fit -> clip (+ report, preview).

Decoding runs in a background thread (OpenCV releases the GIL while it decodes), so the pose model
never waits for frames. A landmark cache (``landmarks_path``) makes a long run resumable: when the
file exists and matches the video and frame range, the pose model is skipped.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rpgkit.video.fit import FitConfig, VideoFit, fit_track
from rpgkit.video.pose import LandmarkTrack, load_landmarks, make_backend, save_landmarks
from rpgkit.video.reader import FrameRange, VideoError, VideoReader


def prefetch(frames: Iterator, depth: int = 8) -> Iterator:
    """Run an iterator in a background thread, ``depth`` items ahead; re-raises its errors here."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    done = object()
    stop = threading.Event()

    def work() -> None:
        try:
            for item in frames:
                if stop.is_set():
                    return
                q.put(item)
        except BaseException as exc:  # handed to the consumer
            q.put(exc)
            return
        q.put(done)

    th = threading.Thread(target=work, daemon=True)
    th.start()
    try:
        while True:
            item = q.get()
            if item is done:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        while th.is_alive():  # unblock a producer waiting on a full queue
            try:
                q.get_nowait()
            except queue.Empty:
                th.join(timeout=0.05)


@dataclass(frozen=True)
class VideoRun:
    fit: VideoFit
    wall_s: float  # whole run: decode + pose + fit
    pose_s: float  # time spent inside the pose backend
    reused_landmarks: bool


def estimate_landmarks(reader: VideoReader, backend: str = "mediapipe", progress=None,
                       **backend_kwargs) -> tuple[LandmarkTrack, float]:
    """Run a pose backend over the reader's frames; returns the track and seconds spent in the model.

    ``progress(done, total)`` is called after every frame when given.
    """
    est = make_backend(backend, **backend_kwargs)
    samples, indices = [], []
    pose_s = 0.0
    try:
        for n, (i, rgb) in enumerate(prefetch(iter(reader)), start=1):
            t0 = time.perf_counter()
            samples.append(est(rgb))
            pose_s += time.perf_counter() - t0
            indices.append(i)
            if progress is not None:
                progress(n, len(reader))
    finally:
        est.close()
    if not samples:
        raise VideoError(reader.info.path, "no frame could be decoded in the requested range")
    info = reader.info
    track = LandmarkTrack.from_frames(samples, indices, reader.fps, (info.width, info.height), est.name)
    return track, pose_s


def _cache_matches(track: LandmarkTrack, reader: VideoReader) -> bool:
    return (track.frame_index.tolist() == list(reader.indices)[: track.num_frames]
            and track.num_frames >= len(reader) - 2
            and tuple(track.image_size) == (reader.info.width, reader.info.height))


def video_to_clip(path: str | os.PathLike, frames: FrameRange = FrameRange(), cfg: FitConfig = FitConfig(),
                  backend: str = "mediapipe", landmarks_path: str | os.PathLike | None = None,
                  progress=None, backend_kwargs: dict | None = None) -> VideoRun:
    """Fit an SMPL clip to the person in a video. Raises :class:`VideoError` on bad input or nobody seen."""
    t0 = time.perf_counter()
    reader = VideoReader(path, frames)
    track, pose_s, reused = None, 0.0, False
    if landmarks_path is not None and Path(landmarks_path).is_file():
        cached = load_landmarks(landmarks_path)
        if _cache_matches(cached, reader):
            track, reused = cached, True
    if track is None:
        track, pose_s = estimate_landmarks(reader, backend, progress, **(backend_kwargs or {}))
        if landmarks_path is not None:
            save_landmarks(track, landmarks_path)
    if not track.detected.any():
        raise VideoError(reader.info.path, f"no person found in any of the {track.num_frames} frames "
                         f"({frames.start}..{frames.end or reader.info.frame_count}, stride {frames.stride})")
    fit = fit_track(track, cfg, source=Path(path).name)
    return VideoRun(fit, time.perf_counter() - t0, pose_s, reused)


def detected_runs(detected: np.ndarray) -> int:
    """Number of gaps (runs of undetected frames), for messages."""
    d = np.diff(np.concatenate([[0], (~detected).astype(np.int8), [0]]))
    return int((d == 1).sum())
