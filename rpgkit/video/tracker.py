"""Following one person through a video: the pose model runs on a crop around that person only.

Each frame, the subject's box is predicted from the last accepted landmarks (constant velocity), a
square crop with a margin around it is resized to ``crop_px`` and handed to the pose model, and the
landmarks are mapped back to the full image (``full = crop / scale + corner``), so the camera and
root fit downstream see full-image pixels. The pose model's own tracking (MediaPipe in video mode)
then works inside a window that moves with the person.

Every detection is checked before it is accepted: its box must be where the subject can be (centre
within ``max_shift`` subject heights of the prediction, plus one height per second lost), its torso
length within ``max_scale`` of the running reference, and its clothes (colour histograms of torso and
thighs, :func:`rpgkit.video.subject.appearance`) within ``max_look`` of the subject's (``max_look_near``
for a detection right at the prediction and of the subject's size: a person turning or stepping into
shade changes colour histograms, a passer-by of another size or place is refused on those). A detection that
fails is someone else: the model is reset, that person is painted over in the crop and the model
looks once more, so a passer-by in front of the subject is skipped rather than followed. When the
subject is not found, the frame is lost (``None``; the fitter interpolates it), the window stops
moving after a few frames and grows by ``search_growth`` subject sizes per second until it covers the
whole frame; the subject is re-acquired only by a detection that passes the same checks, i.e. by
appearance and position continuity, never by jumping to whoever is most visible.

OpenCV's CSRT/KCF trackers (opencv-contrib 5.1) are not used: on this 2-core machine, following a
person-sized box on 720p and 1080p frames cost 2.5-6x (CSRT) and 1-8x (KCF) as much per frame as
MediaPipe Pose itself in the same run, 2-3x even at half resolution, and a correlation tracker
follows whoever covers the box. The pose model's own detector is the tracker here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from rpgkit.video.pose import LM, Landmarks33, PoseBackend, reset_backend
from rpgkit.video.reader import ROTATE_CODES, upright_window
from rpgkit.video.subject import LOOK_SHAPE, Box, Person, _mask_person, appearance, appearance_distance

_SHOULDERS = [LM["left_shoulder"], LM["right_shoulder"]]
_HIPS = [LM["left_hip"], LM["right_hip"]]
_PAD = (114, 114, 114)


@dataclass(frozen=True)
class TrackerConfig:
    """How the subject is followed. Lengths are relative to the subject's box; times in seconds."""

    crop_px: int = 384  # side of the square image the pose model sees
    margin: float = 0.3  # the crop is the box's longer side x (1 + 2 margin), centred on the prediction
    max_shift: float = 0.5  # accepted centre change per frame, in subject heights
    max_scale: float = 1.6  # accepted torso-length ratio to the running reference (and its inverse)
    max_look: float = 0.6  # accepted Bhattacharyya distance of the clothes' colours to the subject's ...
    max_look_near: float = 0.8  # ... and for a detection right where the subject was predicted, of its size
    near_shift: float = 0.25  # "right where": centre within this many heights, torso ratio within near_scale
    near_scale: float = 1.3
    look_rate: float = 0.1  # how fast the reference appearance follows the subject (per accepted frame)
    search_growth: float = 1.0  # the window grows by this many box sizes per second lost
    coast_frames: int = 5  # frames the window keeps moving with the last velocity once lost
    retries: int = 1  # after a rejection: paint the other person over and look again this many times
    look_every: int = 3  # frames between colour checks while the detection is plainly the followed person


@dataclass
class TrackerLog:
    """What happened, per frame and in total (for the report and the preview)."""

    boxes: list = field(default_factory=list)  # (4,) accepted subject box x, y, w, h, or NaN
    windows: list = field(default_factory=list)  # (4,) the crop window x, y, side, side
    rejections: int = 0  # detections of someone else (or of nobody plausible) refused
    reacquisitions: int = 0  # times the subject was found again after being lost

    def as_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.boxes, float).reshape(-1, 4), np.asarray(self.windows, float).reshape(-1, 4)


def _torso_px(img: np.ndarray) -> float:
    return float(np.linalg.norm(img[_SHOULDERS].mean(axis=0) - img[_HIPS].mean(axis=0)))


def crop_square(frame: np.ndarray, centre: np.ndarray, side: float, out_px: int,
                rotation: int = 0) -> tuple[np.ndarray, float, np.ndarray]:
    """``out_px`` square crop of ``frame`` around ``centre`` with ``side`` pixels (padded grey outside).

    Returns the crop, the scale (crop px per frame px) and the crop's top-left corner in the frame, so
    a crop pixel ``u`` is the frame pixel ``u / scale + corner``. Only the part inside the frame is
    resized and pasted, so padding costs nothing at full resolution.

    ``rotation``: ``frame`` is stored turned (a portrait phone video read with ``upright=False``); centre,
    corner and crop are then of the upright image, and only the small crop is turned upright.
    """
    side_i = max(int(round(side)), 8)
    x0, y0 = int(round(centre[0] - side_i / 2)), int(round(centre[1] - side_i / 2))
    if rotation:
        sx, sy = upright_window(x0, y0, side_i, (frame.shape[1], frame.shape[0]), rotation)
        crop = cv2.rotate(_paste_square(frame, sx, sy, side_i, out_px), ROTATE_CODES[rotation])
    else:
        crop = _paste_square(frame, x0, y0, side_i, out_px)
    return crop, out_px / side_i, np.array([x0, y0], float)


def _paste_square(frame: np.ndarray, x0: int, y0: int, side_i: int, out_px: int) -> np.ndarray:
    h, w = frame.shape[:2]
    s = out_px / side_i
    xa, ya, xb, yb = max(x0, 0), max(y0, 0), min(x0 + side_i, w), min(y0 + side_i, h)
    out = np.full((out_px, out_px, 3), _PAD[0], np.uint8)
    # destination of the part inside the frame, in crop pixels (the same mapping as u = (x - x0) * s)
    u0, v0 = int(round((xa - x0) * s)), int(round((ya - y0) * s))
    u1, v1 = min(int(round((xb - x0) * s)), out_px), min(int(round((yb - y0) * s)), out_px)
    if u1 > u0 and v1 > v0:
        roi = frame[ya:yb, xa:xb]
        # bilinear, as MediaPipe itself samples whole frames (area averaging costs ~10x more here)
        out[v0:v1, u0:u1] = cv2.resize(roi, (u1 - u0, v1 - v0), interpolation=cv2.INTER_LINEAR)
    return out


class SubjectTracker:
    """Per-frame pose of one chosen person (see module doc). Feed every frame in order.

    ``backend`` is a pose backend used on crops (MediaPipe in video mode); ``start`` the person chosen
    in the first frame (:func:`rpgkit.video.subject.choose`) or just a box. ``bgr``: frames come in
    OpenCV's BGR order (only the crop is converted); ``rotation``: frames come as stored in a file with
    that display rotation (only the crop is turned upright). ``image_size`` is of the upright image.
    """

    def __init__(self, backend: PoseBackend, start: Person | Box, fps: float, image_size: tuple[int, int],
                 cfg: TrackerConfig = TrackerConfig(), bgr: bool = True, rotation: int = 0) -> None:
        self.est, self.cfg, self.fps, self.bgr, self.rotation = backend, cfg, float(fps), bgr, rotation
        self.image_size = image_size
        box = start.box if isinstance(start, Person) else start
        self.box = box
        self.vel = np.zeros(2)
        self.side = max(box.w, box.h) * (1 + 2 * cfg.margin)
        self.height = max(box.h, 1.0)
        self.torso = _torso_px(start.landmarks.image_xy) if isinstance(start, Person) else None
        self.look_first = start.look if isinstance(start, Person) else None
        self.look = self.look_first
        self.lost = 0
        self.log = TrackerLog()
        self._near, self._look_d, self._look = False, 0.0, None  # of the detection being checked
        self._since_look = 0

    # --- saving and resuming (the landmark cache of an interrupted run) ---------------------------------

    def state(self) -> dict[str, np.ndarray]:
        """What the tracker knows about the subject, as arrays (see :meth:`restore`)."""
        none = np.full(LOOK_SHAPE, np.nan)
        return {"box": self.box.as_array(), "vel": np.asarray(self.vel, float),
                "scalars": np.array([self.side, self.height, np.nan if self.torso is None else self.torso]),
                "counts": np.array([self.lost, self._since_look, self.log.rejections, self.log.reacquisitions]),
                "look": none if self.look is None else self.look, "look_first":
                none if self.look_first is None else self.look_first}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`state` of a tracker that saw the frames before (the pose model starts afresh)."""
        def look(a):
            a = np.asarray(a, float)
            return None if not np.isfinite(a).all() else a

        self.box = Box(*(float(v) for v in state["box"]))
        self.vel = np.asarray(state["vel"], float).copy()
        side, height, torso = (float(v) for v in state["scalars"])
        self.side, self.height, self.torso = side, height, torso if np.isfinite(torso) else None
        lost, since, rejections, reacquisitions = (int(v) for v in state["counts"])
        self.lost, self._since_look = lost, since
        self.log.rejections, self.log.reacquisitions = rejections, reacquisitions
        self.look, self.look_first = look(state["look"]), look(state["look_first"])

    @staticmethod
    def state_shapes() -> dict[str, tuple[int, ...]]:
        return {"box": (4,), "vel": (2,), "scalars": (3,), "counts": (4,), "look": LOOK_SHAPE, "look_first": LOOK_SHAPE}

    # --- prediction ---------------------------------------------------------------------------------

    def _window(self) -> tuple[np.ndarray, float]:
        c = self.box.centre + self.vel * min(self.lost + 1, self.cfg.coast_frames)
        grow = 1.0 + self.cfg.search_growth * self.lost / self.fps
        side = min(self.side * grow, 1.5 * max(self.image_size))
        return c, side

    # --- checks -------------------------------------------------------------------------------------

    def _is_subject(self, cand: Landmarks33, look_of, centre: np.ndarray) -> str | None:
        """``None`` when ``cand`` can be the subject, else the reason it cannot."""
        cfg = self.cfg
        box = Box.of_landmarks(cand)
        shift = np.linalg.norm(box.centre - centre) / self.height
        if shift > cfg.max_shift + self.lost / self.fps:
            return "position"
        r = 1.0
        if self.torso is not None:
            r = _torso_px(cand.image_xy) / max(self.torso, 1e-6)
            if not 1.0 / cfg.max_scale <= r <= cfg.max_scale:
                return "scale"
        self._near = self.lost == 0 and shift <= cfg.near_shift and 1.0 / cfg.near_scale <= r <= cfg.near_scale
        # colours are compared on every frame that is not plainly the followed person, and on every
        # look_every-th one that is (they change slowly; this is the tracker's only per-frame image work)
        self._since_look = 0 if not self._near else self._since_look + 1
        look = look_of() if self.look is None or self._since_look % cfg.look_every == 0 else None
        self._look = look
        if self.look is not None:
            if look is None:  # not looked at (plainly the subject), or too small to tell
                return None if self.lost == 0 else "appearance"
            self._look_d = d = self._look_distance(look)
            # where the subject was predicted and of its size, only a clearly different look vetoes
            if d > (cfg.max_look_near if self._near else cfg.max_look):
                return "appearance"
        return None

    def _look_distance(self, look: np.ndarray) -> float:
        d = appearance_distance(look, self.look)
        return d if self.look_first is None else min(d, appearance_distance(look, self.look_first))

    def _accept(self, cand: Landmarks33) -> None:
        look = self._look
        cfg = self.cfg
        box = Box.of_landmarks(cand)
        if self.lost == 0:
            self.vel = 0.5 * self.vel + 0.5 * (box.centre - self.box.centre)
        else:
            self.vel = np.zeros(2)
            self.log.reacquisitions += 1
        self.box = box
        self.side = 0.7 * self.side + 0.3 * max(box.w, box.h) * (1 + 2 * cfg.margin)
        self.height = 0.8 * self.height + 0.2 * max(box.h, 1.0)
        t = _torso_px(cand.image_xy)
        self.torso = t if self.torso is None else 0.9 * self.torso + 0.1 * t
        if look is not None:
            if self.look is None:
                self.look = self.look_first = look
            elif self._near and self._look_d < 0.4:  # follow the subject's look (turns, light), not a mix
                self.look = (1 - cfg.look_rate) * self.look + cfg.look_rate * look
        self.lost = 0

    # --- one frame ----------------------------------------------------------------------------------

    def __call__(self, frame: np.ndarray) -> Landmarks33 | None:
        centre, side = self._window()
        crop, s, corner = crop_square(frame, centre, side, self.cfg.crop_px, self.rotation)
        rgb = cv2.cvtColor(crop, cv2.COLOR_BGR2RGB) if self.bgr else crop
        self.log.windows.append([corner[0], corner[1], side, side])
        fill = np.array(_PAD, np.uint8)
        for attempt in range(1 + self.cfg.retries):
            lm = self.est(rgb)
            if lm is None:
                break
            cand = Landmarks33(lm.image_xy / s + corner, lm.world_xyz, lm.visibility)
            if self._is_subject(cand, lambda lm=lm, rgb=rgb: appearance(rgb, lm.image_xy), centre) is None:
                self._accept(cand)
                self.log.boxes.append(self.box.as_array())
                return cand
            self.log.rejections += 1
            reset_backend(self.est)  # forget the other person, detect afresh
            if attempt < self.cfg.retries:
                rgb = rgb.copy()
                _mask_person(rgb, lm, fill)
        self.lost += 1
        self.log.boxes.append(np.full(4, np.nan))
        return None
