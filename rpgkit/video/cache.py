"""The landmark cache of ``rpgkit video --landmarks``: a finished run is reused, an interrupted one resumed.

The cache is a landmark file (:func:`rpgkit.video.pose.save_landmarks`) plus what makes it safe to use
again (:class:`CacheKey`): the video it was made from (file size, frame count, fps, frame size, codec),
the frame range, the pose backend and the ``--subject`` choice, and whether it covers every frame.

While the pose model runs, the cache is rewritten every :data:`CHECKPOINT_S` seconds (less often when a
long video's cache takes a while to write: saving stays under ~5 % of the run) and on Ctrl-C, with the
frames done so far and the subject tracker's state. Every write goes to a temp file that is then
renamed onto the cache, so a kill -9 at any moment leaves the previous version or the new one, never
a half-written file (a temp file it leaves is removed by the next run). The same command run again
resumes at the next frame: the tracker continues from its saved state; the pose model starts afresh
(MediaPipe's own frame-to-frame tracking is not saved), so the frames after the resume point can
differ slightly from an uninterrupted run.

A cache made for another video or other settings, or whose frames are not the run's first frames, is
not used: it is recomputed and replaced. A file that is not a landmark file at all is refused (it may
be someone's data, not a cache).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from rpgkit.video.pose import Landmarks33, LandmarkTrack, load_landmarks, save_landmarks
from rpgkit.video.reader import VideoReader

CHECKPOINT_S = 10.0  # seconds of pose-model work between two saves of an unfinished cache
_PREFIX = "cache_"


@dataclass(frozen=True)
class CacheKey:
    """What a cache was made for; a cache is used only when all of it is equal."""

    video_bytes: int
    frame_count: int
    fps: float
    width: int
    height: int
    codec: str
    start: int
    end: int  # -1: to the end of the video
    stride: int
    backend: str
    subject: str  # the --subject choice ("" for whole frames)

    @classmethod
    def of(cls, reader: VideoReader, backend: str, subject: str) -> CacheKey:
        info, fr = reader.info, reader.frames
        return cls(os.stat(info.path).st_size, info.frame_count, round(info.fps, 6), info.width, info.height,
                   info.codec, fr.start, -1 if fr.end is None else fr.end, fr.stride, backend, subject)

    def arrays(self) -> dict[str, np.ndarray]:
        return {f"{_PREFIX}key_{f.name}": np.asarray(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_arrays(cls, data: dict[str, np.ndarray]) -> CacheKey | None:
        try:
            values = {f.name: data[f"{_PREFIX}key_{f.name}"].item() for f in fields(cls)}
        except (KeyError, ValueError):  # written by an older rpgkit, or not by rpgkit
            return None
        return cls(**values)


@dataclass(frozen=True)
class Resume:
    """An unfinished cache: the frames done, and the subject tracker's state after the last of them."""

    track: LandmarkTrack
    tracker: dict[str, np.ndarray] | None  # SubjectTracker.state(); None for whole-frame runs
    selection: np.ndarray | None  # (position, frame_index, people) of the subject choice

    @property
    def frames(self) -> int:
        return self.track.num_frames

    def samples(self) -> list[Landmarks33 | None]:
        tr = self.track
        return [Landmarks33(tr.image_xy[t], tr.world_xyz[t], tr.visibility[t]) if tr.detected[t] else None
                for t in range(tr.num_frames)]


class LandmarkCache:
    """The cache file at ``path`` for one run (``key``) over ``reader``'s frames."""

    def __init__(self, path: str | os.PathLike, reader: VideoReader, key: CacheKey) -> None:
        self.path, self.reader, self.key = Path(path), reader, key
        self.every_s = CHECKPOINT_S  # (read when made, so a test can shorten it)
        self.saved_frames = 0  # frames in the cache as last written by this run

    def read(self) -> LandmarkTrack | Resume | None:
        """The finished track, a :class:`Resume` for an unfinished one, or ``None`` (absent or not for this run).

        Raises :class:`rpgkit.errors.MotionFormatError` when the file is not a landmark file.
        """
        self._remove_stale_temps()
        if not self.path.is_file():
            return None
        track = load_landmarks(self.path)  # refuses what is not a landmark file
        with np.load(self.path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files if k.startswith(_PREFIX)}
        if CacheKey.from_arrays(data) != self.key or track.backend != self.key.backend \
                or track.subject != self.key.subject:
            return None
        n, indices = track.num_frames, list(self.reader.indices)
        if n == 0 or track.frame_index.tolist() != indices[:n] or \
                tuple(track.image_size) != (self.key.width, self.key.height):
            return None
        complete = bool(data.get(f"{_PREFIX}complete", np.asarray(False)))
        if complete:
            # the container may promise a frame or two more than it holds (see VideoReader._short)
            return track if n >= len(indices) - 2 else None
        if n >= len(indices):  # killed after the last frame, before the finished cache was written
            return track
        tracker = self._tracker_state(data)
        selection = data.get(f"{_PREFIX}selection")
        if self.key.subject and (tracker is None or selection is None or selection.shape != (3,)
                                 or track.subject_box is None):
            return None
        return Resume(track, tracker, selection)

    def save(self, track: LandmarkTrack, complete: bool, tracker: dict[str, np.ndarray] | None = None,
             selection: tuple[int, int, int] | None = None) -> None:
        extra = {**self.key.arrays(), f"{_PREFIX}complete": np.asarray(complete)}
        if tracker is not None:
            extra.update({f"{_PREFIX}tracker_{k}": np.asarray(v) for k, v in tracker.items()})
        if selection is not None:
            extra[f"{_PREFIX}selection"] = np.asarray(selection, dtype=np.int64)
        save_landmarks(track, self.path, extra)
        self.saved_frames = track.num_frames

    @staticmethod
    def _tracker_state(data: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
        from rpgkit.video.tracker import SubjectTracker

        state = {}
        for k, shape in SubjectTracker.state_shapes().items():
            a = data.get(f"{_PREFIX}tracker_{k}")
            if a is None or a.shape != shape or not np.issubdtype(a.dtype, np.number):
                return None
            state[k] = a
        return state

    def _remove_stale_temps(self) -> None:
        """Temp files of this cache that a killed run left behind (see :class:`rpgkit.atomic.PendingFile`)."""
        pattern = re.compile(rf"^\.{re.escape(self.path.stem)}\.[A-Za-z0-9_]{{8}}\.npz$")
        folder = self.path.parent
        if folder.is_dir():
            for p in folder.iterdir():
                if pattern.match(p.name) and p.is_file():
                    p.unlink(missing_ok=True)
