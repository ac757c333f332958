"""``rpgkit video`` end to end: decode -> choose the subject -> track + pose -> fit -> clip (+ report, preview).

Decoding runs in a background thread (OpenCV releases the GIL while it decodes), so the pose model
never waits for frames. With a subject (the default, ``SubjectSpec("auto")``) the pose model runs on a
crop that follows one person (:mod:`rpgkit.video.tracker`); ``subject=None`` gives it whole frames.
A landmark cache (``landmarks_path``, :mod:`rpgkit.video.cache`) makes a long run resumable: when the
file holds all frames of the same video, frame range and subject choice, the pose model is skipped;
an unfinished one (Ctrl-C, kill -9) is continued from its next frame. Frames smaller than
:data:`MIN_FRAME_SIZE` are refused.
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

from rpgkit.errors import Interrupted
from rpgkit.video.cache import CacheKey, LandmarkCache, Resume
from rpgkit.video.fit import FitConfig, VideoFit, fit_track
from rpgkit.video.pose import LandmarkTrack, PoseBackend, make_backend, reset_backend
from rpgkit.video.reader import ROTATE_CODES, FrameRange, VideoError, VideoInfo, VideoReader
from rpgkit.video.subject import Box, Person, SubjectSpec, choose, find_people, presence_in
from rpgkit.video.tracker import SubjectTracker, TrackerConfig, TrackerLog

IMAGE_BACKENDS = ("mediapipe", "onnx")  # backends that look at pixels (and so can run on crops)
# (longer side, shorter side) px: below, the pose model finds nobody, or garbage (a 16x9 taiji.mp4 gave
# 7 % "detected" and no reprojection; at 64x36 2 %; at 96x54 95 % and a 1.6 m stature, as at 720p)
MIN_FRAME_SIZE = (64, 48)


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
    resumed_frames: int = 0  # frames whose landmarks came from an interrupted run's cache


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
                       cache: LandmarkCache | None = None, resume: Resume | None = None,
                       **backend_kwargs) -> tuple[LandmarkTrack, float, Tracking | None]:
    """Run a pose backend over the reader's frames: returns the track, seconds spent in the model (and
    the tracker), and what the tracker did. With ``subject`` (image backends only) the pose model
    follows that person on crops; frames before the subject is first seen are undetected.

    ``progress(done, total)`` is called after every frame when given. ``cache``: the unfinished track
    is saved there every ``cache.every_s`` seconds and on Ctrl-C (the
    ``KeyboardInterrupt`` then goes on); ``resume``: an unfinished cache to continue from its next frame.
    """
    info = reader.info
    selection = tracker = None
    tracked = subject is not None and backend in IMAGE_BACKENDS
    done = resume.frames if resume is not None else 0
    est = make_backend(backend, **backend_kwargs)
    if tracked and resume is None:
        try:
            selection = select_subject(reader, subject, still_image(est))
        except BaseException:
            est.close()
            raise
        reset_backend(est)
    elif tracked:
        pos, index, people = (int(v) for v in resume.selection)
        selection = Selection(pos, index, Box(*(float(v) for v in resume.tracker["box"])), people, subject)
    # the tracker crops frames as decoded (BGR, a portrait video still lying on its side) and converts
    # and turns only the crop
    rotation = info.rotation_deg if info.rotation_deg in ROTATE_CODES else 0
    if selection is not None:
        tracker = SubjectTracker(est, selection.start, reader.fps, (info.width, info.height), tracker_cfg,
                                 bgr=True, rotation=rotation)
        if resume is not None:
            tracker.restore(resume.tracker)
    samples = resume.samples() if resume is not None else []
    indices = resume.track.frame_index.tolist() if resume is not None else []
    boxes = list(resume.track.subject_box) if resume is not None and tracked else []
    pose_s = 0.0
    frames = reader.reformatted(bgr=True, upright=not rotation, skip=done) if tracked else reader.reformatted(
        reader.bgr, reader.upright, skip=done)

    def partial() -> LandmarkTrack:
        m = min(len(samples), len(indices), len(boxes) if tracked else len(samples))  # Ctrl-C between appends
        return LandmarkTrack.from_frames(samples[:m], indices[:m], reader.fps, (info.width, info.height), est.name,
                                         np.asarray(boxes[:m]).reshape(-1, 4) if tracked else None,
                                         str(subject) if tracked else "")

    def save_partial() -> None:
        if cache is not None and samples and (not tracked or tracker is not None):
            sel = (selection.position, selection.frame_index, selection.people) if selection is not None else None
            cache.save(partial(), False, tracker.state() if tracker is not None else None, sel)

    last_save, save_s = time.perf_counter(), 0.0
    try:
        for n, (i, image) in enumerate(prefetch(iter(frames)), start=done + 1):
            t0 = time.perf_counter()
            box = None
            if not tracked:
                sample = est(image)
            elif tracker is None or n - 1 < selection.position:
                sample, box = None, np.full(4, np.nan)
            else:
                sample = tracker(image)
                box = tracker.log.boxes[-1]
            pose_s += time.perf_counter() - t0
            samples.append(sample)
            if tracked:
                boxes.append(box)
            indices.append(i)
            if progress is not None:
                progress(n, len(reader))
            # a long video's cache takes a while to write: saving stays under ~5 % of the run
            if cache is not None and time.perf_counter() - last_save >= max(cache.every_s, 20 * save_s):
                t_save = time.perf_counter()
                save_partial()
                last_save = time.perf_counter()
                save_s = last_save - t_save
    except KeyboardInterrupt:
        save_partial()
        raise
    finally:
        est.close()
    if not samples:
        raise VideoError(info.path, "no frame could be decoded in the requested range")
    track = partial()
    tracking = Tracking(selection, tracker.log if tracker is not None else TrackerLog()) if tracked else None
    return track, pose_s, tracking


def check_frame_size(info: VideoInfo) -> None:
    """Refuse frames too small for the pose model to find a person in (:data:`MIN_FRAME_SIZE`)."""
    long_px, short_px = MIN_FRAME_SIZE
    if max(info.width, info.height) < long_px or min(info.width, info.height) < short_px:
        raise VideoError(info.path, f"field 'frame size': {info.width}x{info.height} pixels is too small for the "
                         f"pose model; rpgkit video needs at least {long_px}x{short_px} (or {short_px}x{long_px})")


def _backend_label(backend: str, backend_kwargs: dict | None) -> str:
    """The backend and its settings (an ONNX model's file), as the landmark cache records them."""
    if not backend_kwargs:
        return backend
    return backend + "(" + ", ".join(f"{k}={v}" for k, v in sorted(backend_kwargs.items())) + ")"


def video_to_clip(path: str | os.PathLike, frames: FrameRange = FrameRange(), cfg: FitConfig = FitConfig(),
                  backend: str = "mediapipe", landmarks_path: str | os.PathLike | None = None,
                  progress=None, backend_kwargs: dict | None = None,
                  subject: SubjectSpec | None = SubjectSpec(), tracker_cfg: TrackerConfig = TrackerConfig()
                  ) -> VideoRun:
    """Fit an SMPL clip to one person in a video (``subject``, see :mod:`rpgkit.video.subject`; ``None``:
    whole frames). Raises :class:`VideoError` on bad input or nobody seen.

    ``landmarks_path``: the landmark cache (:mod:`rpgkit.video.cache`): a finished one is reused, an
    unfinished one (Ctrl-C, kill -9) resumed; on Ctrl-C it is saved and :class:`Interrupted` raised.
    """
    t0 = time.perf_counter()
    reader = VideoReader(path, frames)
    check_frame_size(reader.info)
    track, pose_s, reused, tracking, resume = None, 0.0, False, None, None
    tracked = subject is not None and backend in IMAGE_BACKENDS
    cache = None
    if landmarks_path is not None:
        key = CacheKey.of(reader, _backend_label(backend, backend_kwargs), str(subject) if tracked else "")
        cache = LandmarkCache(landmarks_path, reader, key)
        found = cache.read()
        if isinstance(found, Resume):
            resume = found
        elif found is not None:
            track, reused = found, True
    if track is None:
        try:
            track, pose_s, tracking = estimate_landmarks(reader, backend, progress, subject, tracker_cfg, cache,
                                                         resume, **(backend_kwargs or {}))
        except KeyboardInterrupt:
            if cache is None or cache.saved_frames == 0:
                raise
            raise Interrupted(f"interrupted, saved the landmarks of the first {cache.saved_frames} of {len(reader)} "
                              f"frames in {cache.path} (run the same command again to resume)") from None
        if cache is not None:
            cache.save(track, complete=True)
    if not track.detected.any():
        raise VideoError(reader.info.path, f"no person found in any of the {track.num_frames} frames "
                         f"({frames.start}..{frames.end or reader.info.frame_count}, stride {frames.stride})")
    try:
        fit = fit_track(track, cfg, source=Path(path).name)
    except KeyboardInterrupt:
        if cache is None:
            raise
        raise Interrupted(f"interrupted while fitting; the landmarks of all {track.num_frames} frames are saved in "
                          f"{cache.path} (run the same command again to reuse them)") from None
    return VideoRun(fit, time.perf_counter() - t0, pose_s, reused, tracking,
                    resume.frames if resume is not None else 0)


def detected_runs(detected: np.ndarray) -> int:
    """Number of gaps (runs of undetected frames), for messages."""
    d = np.diff(np.concatenate([[0], (~detected).astype(np.int8), [0]]))
    return int((d == 1).sum())
