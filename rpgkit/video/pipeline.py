"""``rpgkit video`` end to end: decode -> choose the subject -> track + pose -> fit -> clip (+ report, preview).

Decoding runs in a background thread (OpenCV releases the GIL while it decodes), so the pose model
never waits for frames. With a subject (the default, ``SubjectSpec("auto")``) the pose model runs on a
crop that follows one person (:mod:`rpgkit.video.tracker`); ``subject=None`` gives it whole frames.
A landmark cache (``landmarks_path``) makes a long run resumable: when the file exists and matches
the video, frame range and subject choice, the pose model is skipped.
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
from rpgkit.video.pose import (
    LandmarkTrack,
    PoseBackend,
    load_landmarks,
    make_backend,
    reset_backend,
    save_landmarks,
)
from rpgkit.video.reader import FrameRange, VideoError, VideoReader
from rpgkit.video.subject import Box, Person, SubjectSpec, choose, find_people, presence_in
from rpgkit.video.tracker import SubjectTracker, TrackerConfig, TrackerLog

IMAGE_BACKENDS = ("mediapipe", "onnx")  # backends that look at pixels (and so can run on crops)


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
class Selection:
    """Who was chosen as the subject, where (the first frame in which anyone was found), among whom."""

    position: int  # index of that frame among the reader's frames
    frame_index: int  # ... and in the video
    start: Person | Box  # the person (or, for a box nobody overlaps, the box) tracking starts from
    people: int  # people found in that frame
    spec: SubjectSpec


@dataclass(frozen=True)
class Tracking:
    """The subject choice and what the tracker did."""

    selection: Selection | None  # None: nobody found in any frame
    log: TrackerLog


@dataclass(frozen=True)
class VideoRun:
    fit: VideoFit
    wall_s: float  # whole run: decode + pose + fit
    pose_s: float  # time spent inside the pose backend (and the tracker around it)
    reused_landmarks: bool
    tracking: Tracking | None = None  # None for whole-frame runs and reused landmarks


def still_image(est: PoseBackend):
    """The backend as a still-image estimator: it forgets the last person before every call, so its
    person detector runs each time (one model serves both finding people and following one)."""

    def find(rgb: np.ndarray):
        reset_backend(est)
        return est(rgb)

    return find


def select_subject(reader: VideoReader, spec: SubjectSpec, finder, scan_s: float = 0.25,
                   lookahead_s: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0)) -> Selection | None:
    """Find the first frame with anyone in it (looking every ``scan_s`` seconds) and choose the subject.

    ``finder(rgb)`` is a still-image pose estimator (:func:`still_image`).
    ``auto`` with several people also looks at the frames ``lookahead_s`` later, for presence.
    Returns ``None`` when nobody is found in the whole range.
    """
    scan = max(1, int(round(scan_s * reader.fps)))
    small = spec.mode in ("index", "center", "box")  # small far people matter to these choices
    w, h = reader.info.width, reader.info.height
    first: tuple[int, int, list[Person]] | None = None
    later: list[list[Person]] = []
    wanted: set[int] = set()
    for pos, (i, rgb) in enumerate(reader):
        if first is None:
            if pos % scan and not (spec.mode == "box" and pos == 0):
                continue
            people = find_people(rgb, finder, small_people=small)
            if spec.mode == "box" and not people and pos == 0:
                return Selection(0, i, spec.box, 0, spec)
            if not people:
                continue
            first = (pos, i, people)
            if spec.mode != "auto" or len(people) == 1:
                break
            wanted = {pos + int(round(s * reader.fps)) for s in lookahead_s}
        elif pos in wanted:
            later.append(find_people(rgb, finder, small_people=small))
            if len(later) == len(wanted):
                break
    if first is None:
        return None
    pos, i, people = first
    presence = [presence_in(later, p) for p in people] if spec.mode == "auto" else None
    chosen = choose(people, spec, (w, h), presence, where=f" in frame {i}")
    return Selection(pos, i, chosen if chosen is not None else spec.box, len(people), spec)


def estimate_landmarks(reader: VideoReader, backend: str = "mediapipe", progress=None,
                       subject: SubjectSpec | None = None, tracker_cfg: TrackerConfig = TrackerConfig(),
                       **backend_kwargs) -> tuple[LandmarkTrack, float, Tracking | None]:
    """Run a pose backend over the reader's frames: returns the track, seconds spent in the model (and
    the tracker), and what the tracker did. With ``subject`` (image backends only) the pose model
    follows that person on crops; frames before the subject is first seen are undetected.

    ``progress(done, total)`` is called after every frame when given.
    """
    info = reader.info
    selection = tracker = None
    tracked = subject is not None and backend in IMAGE_BACKENDS
    est = make_backend(backend, **backend_kwargs)
    if tracked:
        try:
            selection = select_subject(reader, subject, still_image(est))
        except BaseException:
            est.close()
            raise
        reset_backend(est)
    if selection is not None:
        tracker = SubjectTracker(est, selection.start, reader.fps, (info.width, info.height), tracker_cfg, bgr=True)
    samples, indices, boxes = [], [], []
    pose_s = 0.0
    frames = VideoReader(info.path, reader.frames, reader.allow_short, bgr=True) if tracked else reader
    try:
        for n, (i, image) in enumerate(prefetch(iter(frames)), start=1):
            t0 = time.perf_counter()
            if not tracked:
                samples.append(est(image))
            elif tracker is None or n - 1 < selection.position:
                samples.append(None)
                boxes.append(np.full(4, np.nan))
            else:
                samples.append(tracker(image))
                boxes.append(tracker.log.boxes[-1])
            pose_s += time.perf_counter() - t0
            indices.append(i)
            if progress is not None:
                progress(n, len(reader))
    finally:
        est.close()
    if not samples:
        raise VideoError(info.path, "no frame could be decoded in the requested range")
    track = LandmarkTrack.from_frames(samples, indices, reader.fps, (info.width, info.height), est.name,
                                      np.asarray(boxes).reshape(-1, 4) if tracked else None,
                                      str(subject) if tracked else "")
    tracking = Tracking(selection, tracker.log if tracker is not None else TrackerLog()) if tracked else None
    return track, pose_s, tracking


def _cache_matches(track: LandmarkTrack, reader: VideoReader, subject: str) -> bool:
    return (track.frame_index.tolist() == list(reader.indices)[: track.num_frames]
            and track.num_frames >= len(reader) - 2
            and tuple(track.image_size) == (reader.info.width, reader.info.height)
            and track.subject == subject)


def video_to_clip(path: str | os.PathLike, frames: FrameRange = FrameRange(), cfg: FitConfig = FitConfig(),
                  backend: str = "mediapipe", landmarks_path: str | os.PathLike | None = None,
                  progress=None, backend_kwargs: dict | None = None,
                  subject: SubjectSpec | None = SubjectSpec(), tracker_cfg: TrackerConfig = TrackerConfig()
                  ) -> VideoRun:
    """Fit an SMPL clip to one person in a video (``subject``, see :mod:`rpgkit.video.subject`; ``None``:
    whole frames). Raises :class:`VideoError` on bad input or nobody seen."""
    t0 = time.perf_counter()
    reader = VideoReader(path, frames)
    track, pose_s, reused, tracking = None, 0.0, False, None
    tracked = subject is not None and backend in IMAGE_BACKENDS
    if landmarks_path is not None and Path(landmarks_path).is_file():
        cached = load_landmarks(landmarks_path)
        if _cache_matches(cached, reader, str(subject) if tracked else ""):
            track, reused = cached, True
    if track is None:
        track, pose_s, tracking = estimate_landmarks(reader, backend, progress, subject, tracker_cfg,
                                                     **(backend_kwargs or {}))
        if landmarks_path is not None:
            save_landmarks(track, landmarks_path)
    if not track.detected.any():
        raise VideoError(reader.info.path, f"no person found in any of the {track.num_frames} frames "
                         f"({frames.start}..{frames.end or reader.info.frame_count}, stride {frames.stride})")
    fit = fit_track(track, cfg, source=Path(path).name)
    return VideoRun(fit, time.perf_counter() - t0, pose_s, reused, tracking)


def detected_runs(detected: np.ndarray) -> int:
    """Number of gaps (runs of undetected frames), for messages."""
    d = np.diff(np.concatenate([[0], (~detected).astype(np.int8), [0]]))
    return int((d == 1).sum())
