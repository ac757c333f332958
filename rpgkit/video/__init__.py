"""Monocular video -> SMPL human clip, offline on the CPU (``rpgkit video``).

Reading (:mod:`~rpgkit.video.reader`), pose backends (:mod:`~rpgkit.video.pose`), landmarks to SMPL
joints (:mod:`~rpgkit.video.landmarks`), IK (:mod:`~rpgkit.video.ik`), camera and grounding
(:mod:`~rpgkit.video.camera`, :mod:`~rpgkit.video.grounding`), the fitting stage
(:mod:`~rpgkit.video.fit`), report and preview, and the end-to-end run (:mod:`~rpgkit.video.pipeline`).
"""

from rpgkit.video.fit import FitConfig, VideoFit, fit_track
from rpgkit.video.pipeline import VideoRun, video_to_clip
from rpgkit.video.pose import (
    LANDMARK_NAMES,
    Landmarks33,
    LandmarkTrack,
    PoseBackend,
    backend_names,
    load_landmarks,
    make_backend,
    register_backend,
    save_landmarks,
)
from rpgkit.video.reader import FrameRange, VideoError, VideoInfo, VideoReader, probe_video
from rpgkit.video.report import build_report, write_report

__all__ = [
    "LANDMARK_NAMES", "FitConfig", "FrameRange", "LandmarkTrack", "Landmarks33", "PoseBackend", "VideoError",
    "VideoFit", "VideoInfo", "VideoReader", "VideoRun", "backend_names", "build_report", "fit_track",
    "load_landmarks", "make_backend", "probe_video", "register_backend", "save_landmarks", "video_to_clip",
    "write_report",
]
