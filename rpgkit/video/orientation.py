"""Left/right and front/back flips of a landmark track, found from temporal continuity and repaired.

A monocular pose model cannot always tell a person seen from the front from the same person seen from
the back: both project to the same image. MediaPipe Pose leans towards a figure that faces the camera,
so when someone turns away it often swaps left and right part-way through the turn and reports their
mirror image, i.e. the true body reflected through the image plane (depth reversed) with the left and
right labels exchanged. The image points are unchanged by that error, so it is repaired by swapping
the labels back (image, world landmarks and visibility) and reflecting the hip-centred depth (through
the body's vertical plane across the image, see :func:`mirror_frames`).

Which frames are flipped is decided for the whole track at once (Viterbi over two states per frame,
as reported or mirrored), from

* the *facing direction* of the hip and shoulder axes (yaw about the vertical, camera frame): a body
  turns continuously, so a yaw that jumps at a rate beyond ``max_turn_rate`` costs; the mirrored yaw
  of a frame is ``pi - yaw``, equal to the reported one in profile, which is where flips are cheap;
* the *image-space limb order*: between two frames each left/right pair of landmarks (shoulders to
  ankles) either keeps its labels or swaps them, whichever moves the points less in the image is
  evidence for or against a change of state;
* which way the model says the body faces: it leans towards facing the camera, so a frame it reports
  facing away (``cos(yaw) < 0``) is believed, and mirroring it costs ``away_weight * -cos(yaw)``;
* a cost per change of state (``switch_cost``) and a tiny one per mirrored frame, so a track with no
  evidence is left as reported.

The model does not always swap in one frame: on the rendered CR7 turn it swapped the leg labels one
frame before the torso's, and on that frame the torso's yaw slid back through profile (119, 93, 45,
26 deg while the body went 141 -> 155). Such a frame fits neither state, and in profile both states
have the same yaw, so frame-to-frame continuity has nothing to go on. The search may therefore step
over up to ``max_skip`` frames (``skip_cost`` each), comparing yaw and image limb order across the gap;
a turn is charged per frame it spans, so stepping over frames of a steady turn saves nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpgkit.video.pose import LANDMARK_NAMES, LM, LandmarkTrack

# Landmark index -> its mirror (left <-> right), the centre ones (nose) onto themselves.
MIRROR_LANDMARKS = np.array([
    LM[n.replace("left_", "right_")] if n.startswith("left_") else LM[n.replace("right_", "left_")]
    if n.startswith("right_") else LM[n] for n in LANDMARK_NAMES
])
_PAIRS = [(LM[f"left_{n}"], LM[f"right_{n}"]) for n in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")]
_SHOULDERS = (LM["left_shoulder"], LM["right_shoulder"])
_HIPS = (LM["left_hip"], LM["right_hip"])
_ANKLES = (LM["left_ankle"], LM["right_ankle"])


@dataclass(frozen=True)
class FlipConfig:
    """Costs of the flip search. Rates in rad/s; costs are unitless."""

    max_turn_rate: float = 10.0  # yaw rate counted as one unit of cost (squared); a fast spin is ~12
    image_weight: float = 4.0  # cost per torso length of image motion explained better by the other labels
    switch_cost: float = 2.0  # per change between reported and mirrored
    mirror_cost: float = 0.01  # per mirrored frame (a tie-breaker towards the model's answer)
    away_weight: float = 2.0  # per mirrored frame that the model reported facing away, times -cos(yaw)
    max_skip: int = 2  # frames in a row the search may step over (swapped in part, mid-turn)
    skip_cost: float = 1.0  # per frame stepped over


def facing_yaw(world_xyz: np.ndarray) -> np.ndarray:
    """(T,) yaw [rad] of the body about the camera's vertical axis: 0 facing the camera, +pi/2 facing
    image right, from the left-minus-right hip and shoulder directions of camera-frame landmarks."""
    axes = []
    for left, right in (_HIPS, _SHOULDERS):
        a = world_xyz[:, left] - world_xyz[:, right]
        axes.append(a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-9))
    a = axes[0] + axes[1]
    return np.arctan2(a[:, 2], a[:, 0])


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _swap_evidence(image_xy: np.ndarray, lag: int = 1) -> np.ndarray:
    """(n,) how much better (in torso lengths) swapped labels explain frame i's image points from frame
    i-lag's than the labels as reported; positive: the model swapped left and right between them.
    The first ``lag`` entries are 0."""
    prev, cur = image_xy[:-lag], image_xy[lag:]
    torso = np.linalg.norm(image_xy[:, list(_SHOULDERS)].mean(axis=1) - image_xy[:, list(_HIPS)].mean(axis=1), axis=-1)
    e = np.zeros(len(cur))
    for left, right in _PAIRS:
        keep = np.linalg.norm(cur[:, left] - prev[:, left], axis=-1) + np.linalg.norm(cur[:, right] - prev[:, right],
                                                                                       axis=-1)
        swap = np.linalg.norm(cur[:, left] - prev[:, right], axis=-1) + np.linalg.norm(cur[:, right] - prev[:, left],
                                                                                        axis=-1)
        e += (keep - swap) / 2.0
    scale = np.maximum(np.minimum(torso[:-lag], torso[lag:]), 1e-6) * len(_PAIRS)
    return np.concatenate([np.zeros(lag), np.nan_to_num(e / scale)])


def detect_flips(track: LandmarkTrack, use: np.ndarray, cfg: FlipConfig = FlipConfig()) -> np.ndarray:
    """(T,) True where the reported landmarks are the mirror image of the person (see module doc).

    Only frames in ``use`` (detected, plausible) take part; the others are never flipped.
    """
    return flip_search(track, use, cfg)[0]


def flip_search(track: LandmarkTrack, use: np.ndarray, cfg: FlipConfig = FlipConfig()) -> tuple[np.ndarray, np.ndarray]:
    """``(flipped, skipped)``, both (T,) bool: the mirrored frames, and the frames the search stepped over
    as swapped only in part (see module doc; a skipped frame gets the state nearer its neighbours' yaw)."""
    idx = np.flatnonzero(use)
    flipped = np.zeros(track.num_frames, bool)
    skipped = np.zeros(track.num_frames, bool)
    n = len(idx)
    if n < 2:
        return flipped, skipped
    yaw = facing_yaw(track.world_xyz[idx])
    yaws = np.stack([yaw, _wrap(np.pi - yaw)], axis=1)  # (n, 2) reported, mirrored
    frames = idx.astype(float)
    lags = range(1, min(cfg.max_skip + 1, n - 1) + 1)
    swap = {k: _swap_evidence(track.image_xy[idx], k) for k in lags}
    unary = np.stack([np.zeros(n), cfg.mirror_cost + cfg.away_weight * np.maximum(-np.cos(yaw), 0.0)], axis=1)
    cost = np.full((n, 2), np.inf)
    cost[0] = unary[0]
    back = np.zeros((n, 2, 2), np.int64)  # (previous kept frame, its state)
    for i in range(1, n):
        for k in lags:
            j = i - k
            if j < 0:
                break
            # trans[a, b]: from state a at j to state b at i; a turn is charged per frame it spans, so
            # one step over a gap costs what the same steady turn costs frame by frame
            steps = frames[i] - frames[j]
            turn = _wrap(yaws[i][None, :] - yaws[j][:, None]) * track.fps
            trans = (turn / cfg.max_turn_rate) ** 2 / steps
            e = cfg.image_weight * swap[k][i]
            trans += np.array([[max(e, 0.0), max(-e, 0.0)], [max(-e, 0.0), max(e, 0.0)]])
            trans += cfg.switch_cost * (1 - np.eye(2)) + cfg.skip_cost * (k - 1)
            total = cost[j][:, None] + trans
            best = np.argmin(total, axis=0)
            for b in range(2):
                if total[best[b], b] + unary[i, b] < cost[i, b]:
                    cost[i, b] = total[best[b], b] + unary[i, b]
                    back[i, b] = (j, best[b])
    i, state = n - 1, int(np.argmin(cost[n - 1]))
    while True:
        flipped[idx[i]] = bool(state)
        if i == 0:
            break
        j, prev = back[i, state]
        for m in range(j + 1, i):  # stepped over: the state whose yaw lies nearer the two neighbours'
            d = [abs(_wrap(yaws[m, s] - yaws[i, state])) + abs(_wrap(yaws[m, s] - yaws[j, prev])) for s in (0, 1)]
            flipped[idx[m]] = bool(np.argmin(d))
            skipped[idx[m]] = True
        i, state = int(j), int(prev)
    return flipped, skipped


def body_up(world_xyz: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """(3,) unit mean ankle-centre -> shoulder-centre direction over ``frames`` of camera-frame landmarks
    (the camera's -y when there are none): the body's up as the pose model sees it."""
    w = world_xyz[frames]
    u = (w[:, list(_SHOULDERS)].mean(axis=1) - w[:, list(_ANKLES)].mean(axis=1)).reshape(-1, 3)
    u = u[np.isfinite(u).all(axis=1)]
    u = u.mean(axis=0) if len(u) else np.zeros(3)
    n = np.linalg.norm(u)
    return u / n if n > 1e-9 else np.array([0.0, -1.0, 0.0])


def mirror_frames(track: LandmarkTrack, flipped: np.ndarray, up: np.ndarray | None = None) -> LandmarkTrack:
    """The track with the flipped frames repaired: left/right labels swapped and the hip-centred depth
    reflected through the plane of the image's x axis and the body's ``up`` (default: :func:`body_up`
    of the detected frames that are not flipped).

    That plane, not the image plane, because the model keeps the body's lean towards the camera when it
    mirrors it: on the CR7 turn (camera 8 deg above, looking down) the flipped frames leaned 16.6 deg
    towards the camera in MediaPipe's output, the truth 8.2; reflecting the depth gave -16.6, reflecting
    through the body's up 12.7. With the camera level and the body upright (up = -y) both are the same.
    """
    from dataclasses import replace

    if not flipped.any():
        return track
    if up is None:
        up = body_up(track.world_xyz, track.detected & ~flipped)
    n = np.cross([1.0, 0.0, 0.0], up)
    n = n / max(np.linalg.norm(n), 1e-9)
    img, wld, vis = track.image_xy.copy(), track.world_xyz.copy(), track.visibility.copy()
    img[flipped] = img[flipped][:, MIRROR_LANDMARKS]
    w = wld[flipped][:, MIRROR_LANDMARKS]
    wld[flipped] = w - 2.0 * (w @ n)[..., None] * n
    vis[flipped] = vis[flipped][:, MIRROR_LANDMARKS]
    return replace(track, image_xy=img, world_xyz=wld, visibility=vis)
