"""Which person a video is about: ``--subject`` parsing, person boxes, appearance, first-frame choice.

The pose model (MediaPipe Pose) is single-person: on a whole frame it reports whoever it sees best,
which may change from one frame to the next. rpgkit therefore picks one subject at the start and
follows that person (:mod:`rpgkit.video.tracker`). People are found with the same bundled model run
on still images: after each person is found, their silhouette is painted over and the model looks
again, and the frame is also searched in overlapping squares so that small people are seen too.

``--subject`` values:

* ``auto`` (default): the most visible, most central, longest-present person. Candidates of the first
  frame where anyone is found are scored ``presence * visibility * centrality * sqrt(height share)``,
  where presence is the fraction of a few later frames (up to 2 s on) in which the same person
  (nearest box of a similar appearance) is found again.
* ``largest``: the largest box (area); ``center``: the box nearest the image centre;
* ``X,Y,W,H``: the person best overlapping this box (pixels, top-left corner and size); when nobody
  overlaps it, tracking starts from the box itself;
* ``N``: the N-th person from the left (1 = leftmost).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.video.pose import LM, Landmarks33

SUBJECT_MODES = ("auto", "largest", "center")
_BODY = [LM[n] for n in ("left_shoulder", "right_shoulder", "left_hip", "right_hip", "left_knee", "right_knee",
                         "left_ankle", "right_ankle", "left_elbow", "right_elbow", "nose")]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in pixels: top-left corner ``(x, y)`` and size ``(w, h)``."""

    x: float
    y: float
    w: float
    h: float

    @property
    def centre(self) -> np.ndarray:
        return np.array([self.x + 0.5 * self.w, self.y + 0.5 * self.h])

    @property
    def area(self) -> float:
        return max(self.w, 0.0) * max(self.h, 0.0)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.w, self.h])

    def iou(self, other: Box) -> float:
        ix = max(0.0, min(self.x + self.w, other.x + other.w) - max(self.x, other.x))
        iy = max(0.0, min(self.y + self.h, other.y + other.h) - max(self.y, other.y))
        inter = ix * iy
        union = self.area + other.area - inter
        return inter / union if union > 0 else 0.0

    def shifted(self, d: np.ndarray) -> Box:
        return Box(self.x + float(d[0]), self.y + float(d[1]), self.w, self.h)

    @classmethod
    def around(cls, points: np.ndarray) -> Box:
        lo, hi = np.nanmin(points, axis=0), np.nanmax(points, axis=0)
        return cls(float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1]))

    @classmethod
    def of_landmarks(cls, lm: Landmarks33, min_visibility: float = 0.3) -> Box:
        """Box around the landmarks seen with at least ``min_visibility`` (all of them when fewer than 6)."""
        seen = lm.visibility >= min_visibility
        return cls.around(lm.image_xy[seen] if seen.sum() >= 6 else lm.image_xy)


@dataclass(frozen=True)
class SubjectSpec:
    """A parsed ``--subject`` value: ``mode`` in ``auto|largest|center|box|index``."""

    mode: str = "auto"
    box: Box | None = None
    index: int | None = None  # 1-based, from the left

    @classmethod
    def parse(cls, text: str) -> SubjectSpec:
        """``auto``, ``largest``, ``center``, ``X,Y,W,H`` or ``N``; raises :class:`RpgkitError` otherwise."""
        s = str(text).strip().lower()
        if s in SUBJECT_MODES:
            return cls(s)
        if s == "centre":
            return cls("center")
        parts = s.split(",")
        try:
            if len(parts) == 4:
                x, y, w, h = (float(p) for p in parts)
                if w <= 0 or h <= 0 or x < 0 or y < 0:
                    raise ValueError
                return cls("box", box=Box(x, y, w, h))
            if len(parts) == 1:
                n = int(s)
                if n < 1:
                    raise ValueError
                return cls("index", index=n)
        except ValueError:
            pass
        raise RpgkitError(f"--subject {text!r}: expected auto, largest, center, X,Y,W,H (pixels, positive size) "
                          "or N (the N-th person from the left, from 1)")

    def __str__(self) -> str:
        if self.mode == "box":
            b = self.box
            return f"{b.x:g},{b.y:g},{b.w:g},{b.h:g}"
        return str(self.index) if self.mode == "index" else self.mode


# --- appearance: what the person wears ---------------------------------------------------------------

_HIST_BINS = (12, 3, 2)  # hue, saturation, value (coarse in value: shading changes it most)
LOOK_SHAPE = (2, int(np.prod(_HIST_BINS)))  # what appearance() returns: torso and thigh histograms
_TORSO = [LM[n] for n in ("left_shoulder", "right_shoulder", "right_hip", "left_hip")]
_LEGS = [LM[n] for n in ("left_hip", "right_hip", "right_knee", "left_knee")]


def _region_hist(hsv: np.ndarray, poly: np.ndarray) -> np.ndarray | None:
    mask = np.zeros(hsv.shape[:2], np.uint8)
    cv2.fillConvexPoly(mask, np.round(poly).astype(np.int32), 255)
    if cv2.countNonZero(mask) < 12:
        return None
    hist = cv2.calcHist([hsv], [0, 1, 2], mask, list(_HIST_BINS), [0, 180, 0, 256, 0, 256]).ravel()
    return hist / max(float(hist.sum()), 1e-9)


def appearance(rgb: np.ndarray, image_xy: np.ndarray) -> np.ndarray | None:
    """Colour histograms (2, 72) of the torso (shoulders-hips) and thighs (hips-knees) polygons.

    ``image_xy (33, 2)`` in the pixel frame of ``rpgkit`` (RGB, uint8). The quadrilaterals are shrunk by
    15 % towards their centre so background at the edges counts little. ``None`` when too small.
    """
    step = max(1, min(rgb.shape[:2]) // 192)  # colours need no detail: every step-th pixel
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb[::step, ::step]), cv2.COLOR_RGB2HSV)
    out = []
    for ids in (_TORSO, _LEGS):
        poly = image_xy[ids] / step
        if not np.isfinite(poly).all():
            return None
        c = poly.mean(axis=0)
        h = _region_hist(hsv, c + 0.85 * (poly - c))
        if h is None:
            return None
        out.append(h)
    return np.stack(out)


def appearance_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean Bhattacharyya distance of the two regions' histograms: 0 same colours, 1 disjoint."""
    d = [cv2.compareHist(a[k].astype(np.float32), b[k].astype(np.float32), cv2.HISTCMP_BHATTACHARYYA)
         for k in range(a.shape[0])]
    return float(np.mean(d))


# --- finding everyone in a still frame -----------------------------------------------------------------


@dataclass(frozen=True)
class Person:
    """One person found in a still frame (image landmarks in the frame's pixels)."""

    landmarks: Landmarks33
    box: Box
    visibility: float  # mean over the main body landmarks
    look: np.ndarray | None  # appearance histograms


def _mask_person(rgb: np.ndarray, lm: Landmarks33, fill: np.ndarray) -> None:
    """Paint over a person: the convex hull of the landmarks, widened by a tenth of their height (limbs
    have thickness) and a disc over the head (the landmarks stop at the eyes and ears)."""
    pts = lm.image_xy[np.isfinite(lm.image_xy).all(axis=1)]
    if len(pts) < 3:
        return
    box = Box.around(pts)
    hull = cv2.convexHull(np.round(pts).astype(np.int32))
    colour = [int(v) for v in fill]
    cv2.fillConvexPoly(rgb, hull, colour)
    cv2.polylines(rgb, [hull], True, colour, max(2, int(0.1 * box.h)))
    head = lm.image_xy[LM["nose"]]
    if np.isfinite(head).all():
        cv2.circle(rgb, (int(head[0]), int(head[1])), max(2, int(0.12 * box.h)), colour, -1)


def _crop_detect(pose: Callable, rgb: np.ndarray, x0: int, y0: int, side: int) -> Landmarks33 | None:
    crop = np.ascontiguousarray(rgb[y0:y0 + side, x0:x0 + side])
    lm = pose(crop)
    if lm is None:
        return None
    return Landmarks33(lm.image_xy + [x0, y0], lm.world_xyz, lm.visibility)


def find_people(rgb: np.ndarray, pose: Callable[[np.ndarray], Landmarks33 | None], max_people: int = 6,
                min_visibility: float = 0.5, small_people: bool = True) -> list[Person]:
    """Everyone a still-image pose model finds in ``rgb``: look, paint the person over, look again.

    ``pose`` must be a still-image estimator (no tracking between calls). After the whole frame, the
    frame is searched in overlapping squares of the image's shorter side (small people far away),
    unless ``small_people`` is False and someone was found already.
    People whose main landmarks are mostly seen below ``min_visibility`` are dropped.
    """
    work = rgb.copy()
    fill = np.median(rgb.reshape(-1, 3), axis=0).astype(np.uint8)
    h, w = rgb.shape[:2]
    side = min(h, w)
    windows = [(0, 0, max(h, w))]
    n_tiles = int(np.ceil(max(h, w) / side * 1.5)) if max(h, w) > 1.2 * side else 1
    if n_tiles > 1:
        starts = np.linspace(0, max(h, w) - side, n_tiles).astype(int)
        windows += [(s, 0, side) if w >= h else (0, s, side) for s in starts]
    found: list[Person] = []
    for x0, y0, size in windows:
        if size < max(h, w) and found and not small_people:
            break
        for _ in range(max_people):
            if len(found) >= max_people:
                return found
            lm = _crop_detect(pose, work, x0, y0, size) if size < max(h, w) else pose(work)
            if lm is None:
                break
            _mask_person(work, lm, fill)
            vis = float(np.mean(lm.visibility[_BODY]))
            box = Box.of_landmarks(lm)
            if vis < min_visibility or box.h < 16:
                continue
            if any(box.iou(p.box) > 0.3 for p in found):
                continue
            found.append(Person(lm, box, vis, appearance(rgb, lm.image_xy)))
    return found


def score_auto(p: Person, image_size: tuple[int, int], presence: float) -> float:
    """``auto``'s score: presence x visibility x centrality x sqrt(share of the image height)."""
    w, h = image_size
    d = np.linalg.norm((p.box.centre - [w / 2, h / 2]) / [w / 2, h / 2]) / np.sqrt(2)
    return float(presence * p.visibility * max(1.0 - d, 0.05) * np.sqrt(min(p.box.h / h, 1.0)))


def choose(people: list[Person], spec: SubjectSpec, image_size: tuple[int, int],
           presence: list[float] | None = None, where: str = "") -> Person | None:
    """The person ``spec`` asks for among ``people`` (``None`` for a box nobody overlaps)."""
    if spec.mode == "largest":
        return max(people, key=lambda p: p.box.h * p.box.w)
    if spec.mode == "center":
        c = np.array(image_size) / 2.0
        return min(people, key=lambda p: float(np.linalg.norm(p.box.centre - c)))
    if spec.mode == "index":
        ordered = sorted(people, key=lambda p: float(p.box.centre[0]))
        if spec.index > len(ordered):
            raise RpgkitError(f"--subject {spec.index}: only {len(ordered)} "
                              f"{'person' if len(ordered) == 1 else 'people'} found{where}; "
                              f"use 1..{len(ordered)}, auto, largest, center or a box X,Y,W,H")
        return ordered[spec.index - 1]
    if spec.mode == "box":
        best = max(people, key=lambda p: p.box.iou(spec.box))
        return best if best.box.iou(spec.box) > 0.1 else None
    pres = presence if presence is not None else [1.0] * len(people)
    return max(zip(people, pres, strict=True), key=lambda pp: score_auto(pp[0], image_size, pp[1]))[0]


def presence_in(later: list[list[Person]], p: Person) -> float:
    """Fraction of later frames in which someone near ``p``'s box and of similar appearance is found."""
    if not later:
        return 1.0
    hits = 0
    for people in later:
        for q in people:
            near = np.linalg.norm(q.box.centre - p.box.centre) < 0.75 * max(p.box.h, 1.0)
            alike = p.look is None or q.look is None or appearance_distance(p.look, q.look) < 0.5
            if near and alike:
                hits += 1
                break
    return hits / len(later)
