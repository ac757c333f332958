"""Time-series helpers over batched-first joint tracks: gap filling and zero-lag low-pass filtering."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.signal import butter, sosfiltfilt


def fill_gaps(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Linearly interpolate ``x (T, J, D)`` over time where ``valid (T, J)`` is False.

    Leading and trailing gaps hold the nearest valid value; a joint never valid stays NaN.
    """
    out = np.array(x, dtype=np.float64, copy=True)
    T = out.shape[0]
    t = np.arange(T)
    for j in range(out.shape[1]):
        ok = valid[:, j] & np.all(np.isfinite(out[:, j]), axis=-1)
        if ok.all():
            continue
        if not ok.any():
            out[:, j] = np.nan
            continue
        for d in range(out.shape[2]):
            out[:, j, d] = np.interp(t, t[ok], out[ok, j, d])
    return out


def lowpass(x: np.ndarray, fps: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Zero-phase Butterworth low-pass along axis 0 (forward-backward, so no lag; order doubles).

    ``cutoff_hz <= 0`` or at/above Nyquist returns ``x`` unchanged. Short clips use a shorter pad.
    """
    x = np.asarray(x, dtype=np.float64)
    nyq = 0.5 * fps
    if cutoff_hz <= 0 or cutoff_hz >= nyq or x.shape[0] < 4:
        return x.copy()
    sos = _butter_sos(order, cutoff_hz / nyq).copy()  # scipy's filter wants a writable array
    padlen = min(3 * (2 * len(sos) + 1) * 3, x.shape[0] - 1)
    return sosfiltfilt(sos, x, axis=0, padtype="odd", padlen=padlen)


@lru_cache(maxsize=64)
def _butter_sos(order: int, wn: float) -> np.ndarray:
    """The filter design is the same for every joint of a clip (and costs ~5 ms): made once per cut-off."""
    sos = butter(order, wn, btype="low", output="sos")
    sos.flags.writeable = False
    return sos


def finite_difference(x: np.ndarray, fps: float, order: int = 1) -> np.ndarray:
    """Central differences along axis 0 (velocity for ``order=1``, acceleration for 2), same shape."""
    out = np.asarray(x, dtype=np.float64)
    for _ in range(order):
        out = np.gradient(out, 1.0 / fps, axis=0) if out.shape[0] > 1 else np.zeros_like(out)
    return out
