"""Pose backends: one person's 33 body landmarks per frame, behind one small interface.

A backend turns an RGB frame into a :class:`Landmarks33` sample (or ``None`` when nobody is found).
The landmark set is BlazePose's 33 points (``LANDMARK_NAMES``): every backend maps its own keypoints
onto it, so the fitting code does not care which estimator ran. Built in:

* ``mediapipe``: MediaPipe Pose (``mediapipe==0.10.14``, ``model_complexity=1``, the model bundled in
  the wheel, so nothing is downloaded), image landmarks in pixels and metric world landmarks.
* ``npz``: landmarks computed elsewhere (e.g. by a GPU estimator) and saved with
  :func:`save_landmarks`; the frames are not decoded by a model at all.

* ``onnx``: a user-supplied ONNX model following the contract in :mod:`rpgkit.video.onnx_backend`.

Others register with :func:`register_backend`. (GVHMR/WHAM results are SMPL already: they go to
``rpgkit retarget --format gvhmr`` through :mod:`rpgkit.human`, with no landmark fitting.)
"""

from __future__ import annotations

import contextlib
import os
import zipfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from rpgkit.atomic import write_atomic
from rpgkit.errors import MotionFormatError, RpgkitError, UnknownNameError

LANDMARK_NAMES: tuple[str, ...] = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
    "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel", "right_heel",
    "left_foot_index", "right_foot_index",
)
LM = {n: i for i, n in enumerate(LANDMARK_NAMES)}


@dataclass(frozen=True)
class Landmarks33:
    """One frame's landmarks. Image: pixels (x right, y down); world: metres, camera-aligned axes
    (x right, y down, z away from the camera), origin at the hip midpoint."""

    image_xy: np.ndarray  # (33, 2) px
    world_xyz: np.ndarray  # (33, 3) m
    visibility: np.ndarray  # (33,) in [0, 1]


@dataclass(frozen=True)
class LandmarkTrack:
    """Landmarks of a whole clip, batched over frames; undetected frames hold NaN and visibility 0."""

    image_xy: np.ndarray  # (T, 33, 2) px
    world_xyz: np.ndarray  # (T, 33, 3) m
    visibility: np.ndarray  # (T, 33)
    detected: np.ndarray  # (T,) bool
    frame_index: np.ndarray  # (T,) index of each sample in the video
    fps: float  # of the samples (video fps / stride)
    image_size: tuple[int, int]  # (width, height) px
    backend: str
    subject_box: np.ndarray | None = None  # (T, 4) tracked box x, y, w, h px (NaN where lost), if tracked
    subject: str = ""  # the --subject choice that made this track ("" for whole frames)

    @property
    def num_frames(self) -> int:
        return int(self.detected.shape[0])

    @classmethod
    def from_frames(cls, samples: list[Landmarks33 | None], frame_index: Iterable[int], fps: float,
                    image_size: tuple[int, int], backend: str, subject_box: np.ndarray | None = None,
                    subject: str = "") -> LandmarkTrack:
        T = len(samples)
        img = np.full((T, 33, 2), np.nan)
        wld = np.full((T, 33, 3), np.nan)
        vis = np.zeros((T, 33))
        det = np.zeros(T, dtype=bool)
        for t, s in enumerate(samples):
            if s is not None:
                img[t], wld[t], vis[t], det[t] = s.image_xy, s.world_xyz, s.visibility, True
        return cls(img, wld, vis, det, np.asarray(list(frame_index), dtype=np.int64), float(fps),
                   (int(image_size[0]), int(image_size[1])), backend, subject_box, subject)


class PoseBackend(Protocol):
    """Estimates one person's landmarks per frame. Stateful (trackers): feed frames in order."""

    name: str

    def __call__(self, rgb: np.ndarray) -> Landmarks33 | None:
        """``rgb (H, W, 3) uint8`` -> landmarks, or ``None`` when no person is found."""
        ...

    def close(self) -> None: ...


def reset_backend(est: PoseBackend) -> None:
    """Make a tracking backend detect afresh on the next frame (no-op for backends without state)."""
    reset = getattr(est, "reset", None)
    if reset is not None:
        reset()


@contextlib.contextmanager
def _quiet_stderr():
    """Silence C++ libraries that write to file descriptor 2 directly (not via Python)."""
    try:
        saved = os.dup(2)
    except OSError:  # no real stderr (embedded use)
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


_BLANK = np.zeros((64, 64, 3), np.uint8)


class MediaPipePose:
    """MediaPipe Pose (BlazePose GHUM, full model) in video mode: detection once, then tracking.

    ``model_complexity=1`` is the only model the 0.10.14 wheel bundles (0 and 2 would be downloaded).
    MediaPipe's own temporal filter is turned off: rpgkit smooths later with a zero-lag filter, and
    MediaPipe's one-euro filter lags fast motion (a kick).
    """

    name = "mediapipe"

    def __init__(self, min_detection_confidence: float = 0.5, min_tracking_confidence: float = 0.5,
                 smooth_landmarks: bool = False, static_image_mode: bool = False) -> None:
        import warnings

        os.environ.setdefault("GLOG_minloglevel", "2")  # MediaPipe's C++ start-up chatter
        warnings.filterwarnings("ignore", message=".*GetPrototype.*")  # protobuf, on every process()
        with warnings.catch_warnings(), _quiet_stderr():
            warnings.simplefilter("ignore")
            from mediapipe.python.solutions import pose as mp_pose

            self._pose = mp_pose.Pose(static_image_mode=static_image_mode, model_complexity=1,
                                      smooth_landmarks=smooth_landmarks, enable_segmentation=False,
                                      min_detection_confidence=min_detection_confidence,
                                      min_tracking_confidence=min_tracking_confidence)
            # the first call creates the TFLite delegates (and prints about it); an empty frame
            # finds nobody, so the tracker starts fresh on the first real frame
            self._fresh = False
            self.reset()

    def reset(self) -> None:
        """Forget the person followed so far: the next frame runs the person detector again."""
        if not self._fresh:  # after a frame with nobody found there is nothing to forget
            self._pose.process(_BLANK)  # (the person detector on an empty image: ~25 ms)
            self._fresh = True

    def __call__(self, rgb: np.ndarray) -> Landmarks33 | None:
        h, w = rgb.shape[:2]
        res = self._pose.process(rgb)
        self._fresh = res.pose_landmarks is None
        if res.pose_landmarks is None or res.pose_world_landmarks is None:
            return None
        lm = res.pose_landmarks.landmark
        wl = res.pose_world_landmarks.landmark
        img = np.array([(p.x * w, p.y * h) for p in lm], dtype=np.float64)
        vis = np.array([p.visibility for p in lm], dtype=np.float64)
        wld = np.array([(p.x, p.y, p.z) for p in wl], dtype=np.float64)
        return Landmarks33(img, wld, np.clip(vis, 0.0, 1.0))

    def close(self) -> None:
        self._pose.close()


class NpzLandmarks:
    """Replays landmarks saved with :func:`save_landmarks` (frame by frame, in the same order)."""

    name = "npz"

    def __init__(self, path: str | os.PathLike | None = None) -> None:
        if path is None:
            raise RpgkitError("the npz pose backend replays a landmark file: give it with --landmarks FILE.npz")
        self.track = load_landmarks(path)
        self._t = 0

    def __call__(self, rgb: np.ndarray) -> Landmarks33 | None:
        t, self._t = self._t, self._t + 1
        tr = self.track
        if t >= tr.num_frames or not tr.detected[t]:
            return None
        return Landmarks33(tr.image_xy[t], tr.world_xyz[t], tr.visibility[t])

    def close(self) -> None:
        pass


def _onnx_backend(**kwargs) -> PoseBackend:
    from rpgkit.video.onnx_backend import OnnxPose  # onnxruntime only when asked for

    return OnnxPose(**kwargs)


_BACKENDS: dict[str, Callable[..., PoseBackend]] = {"mediapipe": MediaPipePose, "npz": NpzLandmarks,
                                                    "onnx": _onnx_backend}


def register_backend(name: str, factory: Callable[..., PoseBackend]) -> None:
    """Make ``make_backend(name, **kwargs)`` build ``factory(**kwargs)`` (e.g. an ONNX estimator)."""
    _BACKENDS[name] = factory


def backend_names() -> tuple[str, ...]:
    return tuple(_BACKENDS)


def make_backend(name: str, **kwargs) -> PoseBackend:
    """Build a registered backend; an unknown name raises an error listing the valid ones."""
    if name not in _BACKENDS:
        raise UnknownNameError("pose backend", name, backend_names())
    return _BACKENDS[name](**kwargs)


_TRACK_KEYS = ("image_xy", "world_xyz", "visibility", "detected", "frame_index")


def save_landmarks(track: LandmarkTrack, path: str | os.PathLike, extra: dict[str, np.ndarray] | None = None) -> Path:
    """Write a landmark track (``.npz``) atomically, with the landmark names stored beside the arrays.

    ``extra``: more arrays stored beside (the landmark cache's bookkeeping, :mod:`rpgkit.video.cache`).
    """
    extra = dict(extra or {})
    if track.subject_box is not None:
        extra["subject_box"] = track.subject_box
    return write_atomic(path, lambda f: np.savez(
        f, **{k: getattr(track, k) for k in _TRACK_KEYS}, fps=track.fps, image_size=np.asarray(track.image_size),
        backend=np.asarray(track.backend), landmark_names=np.asarray(LANDMARK_NAMES),
        subject=np.asarray(track.subject), **extra), suffix=".npz")


def load_landmarks(path: str | os.PathLike) -> LandmarkTrack:
    """Read a landmark track; raises :class:`MotionFormatError` naming the bad field."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            return _track_from(path, {k: data[k] for k in data.files})
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:  # not a zip, or a damaged member
        raise MotionFormatError(path, None, f"not a readable .npz file ({exc})") from None


def _track_from(path: Path, data: dict[str, np.ndarray]) -> LandmarkTrack:
    for k in (*_TRACK_KEYS, "fps", "image_size", "landmark_names"):
        if k not in data:
            raise MotionFormatError(path, k, f"missing; a landmark file needs {list(_TRACK_KEYS)}")
    names = tuple(str(n) for n in data["landmark_names"])
    if names != LANDMARK_NAMES:
        raise MotionFormatError(path, "landmark_names", f"expected the 33 BlazePose names {list(LANDMARK_NAMES)}")
    T = data["detected"].shape[0] if data["detected"].ndim == 1 else -1
    for k, shape in (("detected", (T,)), ("frame_index", (T,)), ("image_xy", (T, 33, 2)), ("world_xyz", (T, 33, 3)),
                     ("visibility", (T, 33))):
        if data[k].shape != shape:
            raise MotionFormatError(path, k, f"expected shape {shape}, got {data[k].shape}")
    if data["image_size"].shape != (2,):
        raise MotionFormatError(path, "image_size", f"expected (width, height), got shape {data['image_size'].shape}")
    w, h = (int(v) for v in data["image_size"])
    box = None
    if "subject_box" in data:
        box = data["subject_box"].astype(np.float64)
        if box.shape != (T, 4):
            raise MotionFormatError(path, "subject_box", f"expected shape {(T, 4)}, got {box.shape}")
    return LandmarkTrack(data["image_xy"].astype(np.float64), data["world_xyz"].astype(np.float64),
                         data["visibility"].astype(np.float64), data["detected"].astype(bool),
                         data["frame_index"].astype(np.int64), float(data["fps"]), (w, h),
                         str(data["backend"]) if "backend" in data else "npz", box,
                         str(data["subject"]) if "subject" in data else "")
