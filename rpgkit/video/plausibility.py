"""One person, moving as a body can: frames of a landmark track that cannot be the subject.

A single-person pose model may report someone else for a while (a passer-by in front), or a wildly
wrong body; in the fitted clip that shows as a root that jumps metres in a frame or a body that
changes size. This check runs on the raw per-frame root position (camera frame, from the image, see
:mod:`rpgkit.video.camera`) and the per-frame stature of the metric landmarks, before any smoothing:

1. *Outliers*: a frame whose root is more than ``max_speed * window_s`` from the median of its
   neighbours over ``window_s`` before it and from the median over ``window_s`` after it (or whose
   stature differs from both by more than ``max_stature_change``).
2. *Steps*: where the median root over the next ``window_s`` differs from the median over the last
   ``window_s`` by more than ``max_speed`` allows (or the median stature by ``max_stature_change``),
   the track is cut. Medians make both tests blind to per-frame depth noise.
3. The pieces between cuts are *segments*, chained in time order: a segment continues the chain
   whose last segment it starts near (within ``max_speed`` times the window, plus ``gap_speed``, a
   walking pace, times the time between them) with the same stature, else it starts a new chain.
   The chain with the most frames is the subject (one person, seen on and off); the others are
   someone else.

Frames not kept are lost: the fitter interpolates them like undetected frames, and the report
counts them (``lost_frames``), the rejected segments (``subject_switches``) and single rejected
frames (``implausible_frames``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpgkit.video.pose import LM

_LEGS = [(LM[f"{s}_hip"], LM[f"{s}_knee"], LM[f"{s}_ankle"]) for s in ("left", "right")]
_SHOULDERS = [LM["left_shoulder"], LM["right_shoulder"]]
_HIPS = [LM["left_hip"], LM["right_hip"]]


@dataclass(frozen=True)
class IdentityCheck:
    """Which frames of a track are the subject, moving plausibly."""

    kept: np.ndarray  # (T,) bool: detected and plausible
    rejected: np.ndarray  # (T,) bool: detected but implausible (someone else, or an impossible jump)
    switches: int  # stretches rejected as someone else (a sustained jump away, then back)
    implausible: int  # single frames rejected (a jump away from both neighbours)
    segments: tuple[tuple[int, int], ...]  # [start, stop) frame ranges of the kept segments

    @property
    def lost(self) -> np.ndarray:
        return ~self.kept


def landmark_stature(world_xyz: np.ndarray) -> np.ndarray:
    """(T,) leg + trunk length of metric landmarks [m]: mean over sides of hip-knee-ankle, plus the
    hip-centre to shoulder-centre distance. Bone lengths, so it does not change with the pose."""
    legs = np.mean([np.linalg.norm(world_xyz[:, h] - world_xyz[:, k], axis=-1)
                    + np.linalg.norm(world_xyz[:, k] - world_xyz[:, a], axis=-1) for h, k, a in _LEGS], axis=0)
    trunk = np.linalg.norm(world_xyz[:, _SHOULDERS].mean(axis=1) - world_xyz[:, _HIPS].mean(axis=1), axis=-1)
    return legs + trunk


def _around(x: np.ndarray, k: int) -> np.ndarray:
    """(n, 2k + 1, ...) the values at i - k .. i + k of ``x (n, ...)`` for every i, NaN past the ends."""
    pad = np.full((k, *x.shape[1:]), np.nan)
    w = np.lib.stride_tricks.sliding_window_view(np.concatenate([pad, x, pad]), 2 * k + 1, axis=0)
    return np.moveaxis(w, -1, 1)


def _median(w: np.ndarray) -> np.ndarray:
    """NaN-median over axis 1, NaN where a row has no value (without numpy's all-NaN warning)."""
    out = np.full((w.shape[0], *w.shape[2:]), np.nan)
    has = np.isfinite(w).any(axis=tuple(range(1, w.ndim)))
    if has.any():
        out[has] = np.nanmedian(w[has], axis=1)
    return out


def check_identity(root: np.ndarray, stature: np.ndarray, detected: np.ndarray, fps: float,
                   max_speed: float = 6.0, max_stature_change: float = 0.10, window_s: float = 0.1,
                   gap_speed: float = 1.5) -> IdentityCheck:
    """Frames of the subject: ``root (T, 3)`` [m] raw per-frame root, ``stature (T,)`` [m] (see module doc)."""
    T = len(detected)
    ok = detected & np.isfinite(root).all(axis=1) & np.isfinite(stature) & (stature > 0)
    idx = np.flatnonzero(ok)
    kept = np.zeros(T, bool)
    if len(idx) == 0:
        return IdentityCheck(kept, np.zeros(T, bool), 0, 0, ())
    k = max(2, int(round(window_s * fps)))
    step_m = max_speed * k / fps
    t, r, s = idx / fps, root[idx], stature[idx]
    # 1. outliers: frames far from both the median of the k frames before and of the k frames after
    #    (no further than 2k frames away); a frame at a step matches one side, so it is no outlier
    near_t = np.abs(_around(t, k) - t[:, None]) <= 2 * k / fps
    near_t[:, k] = False
    rw = np.where(near_t[..., None], _around(r, k), np.nan)
    sw = np.where(near_t, _around(s, k), np.nan)
    lost = np.ones(len(idx), bool)
    for side in (slice(0, k), slice(k + 1, 2 * k + 1)):
        m_r, m_s = _median(rw[:, side]), _median(sw[:, side])
        fits = (np.linalg.norm(r - m_r, axis=1) <= step_m) & (np.abs(s / m_s - 1.0) <= max_stature_change)
        lost &= np.where(np.isfinite(m_s), ~fits, True)  # a side without neighbours cannot vouch
    lost &= near_t.sum(axis=1) >= 2
    g = np.flatnonzero(~lost)
    r, s, tg = r[g], s[g], t[g]
    # 2. steps: medians over the k frames before i and the k frames from i on
    n = len(g)
    rw, sw, tw = _around(r, k), _around(s, k), _around(tg, k)
    before, after = slice(0, k), slice(k, 2 * k)
    dt = np.maximum(_median(tw[:, after]) - _median(tw[:, before]), k / fps)
    speed = np.linalg.norm(_median(rw[:, after]) - _median(rw[:, before]), axis=1) / dt
    change = np.abs(_median(sw[:, after]) / _median(sw[:, before]) - 1.0)
    score = np.nan_to_num(np.maximum(speed / max_speed, change / max_stature_change))
    score[0] = 0.0
    local_max = score >= np.nanmax(np.where(np.isfinite(_around(score, k - 1)), _around(score, k - 1), 0), axis=1)
    cuts = []
    for c in np.flatnonzero((score > 1.0) & local_max):
        # the medians place a step only within a frame or two: start the new segment at the first
        # frame nearer to the median after the step than to the one before
        lo, hi = max(c - k, 0), min(c + k, n)
        m_before, m_after = np.median(r[lo:c], axis=0), np.median(r[c:hi], axis=0)
        d_before = np.linalg.norm(r[lo:hi] - m_before, axis=1) / max(np.linalg.norm(m_after - m_before), 1e-9)
        d_after = np.linalg.norm(r[lo:hi] - m_after, axis=1) / max(np.linalg.norm(m_after - m_before), 1e-9)
        if change[c] / max_stature_change > speed[c] / max_speed:  # a stature step: place it by stature
            d_before, d_after = np.abs(s[lo:hi] - np.median(s[lo:c])), np.abs(s[lo:hi] - np.median(s[c:hi]))
        after_side = np.flatnonzero(d_after < d_before)
        cuts.append(lo + int(after_side[0]) if len(after_side) else c)
    bounds = np.unique(np.concatenate([[0], np.clip(cuts, 1, n), [n]]).astype(int))
    segs = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]
    # 3. chain the segments in time: each joins the chain whose end it continues (if any), the longest
    #    chain is the subject
    def end(a: int, b: int, head: bool) -> tuple[np.ndarray, float, float]:
        """Median root, stature and time of a segment's first (or last) k frames."""
        sl = slice(a, min(a + k, b)) if head else slice(max(b - k, a), b)
        return np.median(r[sl], axis=0), float(np.median(s[sl])), float(np.median(tg[sl]))

    chains: list[list[int]] = []
    for j, (a, b) in enumerate(segs):
        p_head, s_head, t_head = end(a, b, head=True)
        best, best_d = None, np.inf
        for c, chain in enumerate(chains):
            p_tail, s_tail, t_tail = end(*segs[chain[-1]], head=False)
            d = np.linalg.norm(p_head - p_tail) / (step_m + gap_speed * max(t_head - t_tail, 0.0))
            if d <= 1.0 and abs(s_head / s_tail - 1.0) <= max_stature_change and d < best_d:
                best, best_d = c, d
        if best is None:
            chains.append([j])
        else:
            chains[best].append(j)
    subject = max(chains, key=lambda ch: sum(segs[j][1] - segs[j][0] for j in ch))
    for j in subject:
        a, b = segs[j]
        kept[idx[g[a:b]]] = True
    rejected = detected & ~kept
    # a switch: a run of rejected frames (over the detected ones) holding a rejected segment
    other = np.zeros(len(idx), bool)
    for j in set(range(len(segs))) - set(subject):
        other[g[segs[j][0]:segs[j][1]]] = True
    d = np.diff(np.concatenate([[0], ~kept[idx], [0]]).astype(np.int8))
    switches = sum(other[a:b].any() for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))
    kept_segments = tuple((int(idx[g[segs[j][0]]]), int(idx[g[segs[j][1] - 1]]) + 1) for j in subject)
    return IdentityCheck(kept, rejected, int(switches), int(len(idx) - n), kept_segments)
