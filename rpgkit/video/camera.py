"""Pinhole camera assumptions and the person's root track in camera coordinates.

MediaPipe's world landmarks are metric but centred on the hips; their axes follow the camera (x right,
y down, z away from the camera). With a pinhole camera of focal length ``f`` and principal point at the
image centre, the hip-centre position ``t`` in camera coordinates is the one that projects the 3D
landmarks onto the detected 2D ones: for each landmark ``u = f (X + t_x) / (Z + t_z) + c_x`` (same for
``v``), which is linear in ``t``. The depth therefore comes from the body's metric size against its size
in pixels: a person assumed taller is placed further away. The default focal length is the image
diagonal in pixels (a 53 degree diagonal field of view), the usual guess when the camera is unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics in pixels. ``focal_px`` is the same along x and y (square pixels)."""

    focal_px: float
    cx: float
    cy: float

    @classmethod
    def default_for(cls, width: int, height: int, focal_px: float | None = None) -> PinholeCamera:
        f = float(np.hypot(width, height)) if focal_px is None else float(focal_px)
        return cls(f, width / 2.0, height / 2.0)

    def project(self, p_cam: np.ndarray) -> np.ndarray:
        """``(..., 3)`` camera-frame points (m) -> ``(..., 2)`` pixels."""
        z = np.maximum(p_cam[..., 2], 1e-6)
        return np.stack([self.focal_px * p_cam[..., 0] / z + self.cx,
                         self.focal_px * p_cam[..., 1] / z + self.cy], axis=-1)


def solve_root_translation(world_xyz: np.ndarray, image_xy: np.ndarray, weight: np.ndarray,
                           cam: PinholeCamera, iterations: int = 2) -> np.ndarray:
    """Camera-frame position of the landmarks' origin, per frame.

    Args:
        world_xyz: (T, L, 3) metric landmarks, camera-aligned axes, origin at the hip midpoint.
        image_xy: (T, L, 2) the same landmarks in pixels.
        weight: (T, L) per-landmark weight (visibility); frames with no weight give NaN.
        iterations: re-weightings by ``1/depth`` so the residual approximates pixel error.

    Returns:
        (T, 3) translation ``t`` in metres such that ``project(world_xyz + t) ~ image_xy``.
    """
    X, Y, Z = world_xyz[..., 0], world_xyz[..., 1], world_xyz[..., 2]
    du = image_xy[..., 0] - cam.cx
    dv = image_xy[..., 1] - cam.cy
    f = cam.focal_px
    T, L = X.shape
    A = np.zeros((T, 2 * L, 3))
    b = np.zeros((T, 2 * L))
    A[:, :L, 0] = f
    A[:, :L, 2] = -du
    b[:, :L] = du * Z - f * X
    A[:, L:, 1] = f
    A[:, L:, 2] = -dv
    b[:, L:] = dv * Z - f * Y
    ok = np.isfinite(A).all(axis=(1, 2)) & np.isfinite(b).all(axis=1)
    A = np.nan_to_num(A)
    b = np.nan_to_num(b)
    w = np.nan_to_num(np.concatenate([weight, weight], axis=1))
    t = np.full((T, 3), np.nan)
    depth_w = np.ones_like(w)
    for _ in range(max(1, iterations)):
        ww = w * depth_w
        AtA = np.einsum("tki,tk,tkj->tij", A, ww, A) + 1e-9 * np.eye(3)
        Atb = np.einsum("tki,tk,tk->ti", A, ww, b)
        t = np.linalg.solve(AtA, Atb[..., None])[..., 0]
        depth = np.maximum(np.concatenate([Z, Z], axis=1) + t[:, 2:3], 0.1)
        depth_w = 1.0 / np.nan_to_num(depth, nan=1.0) ** 2
    t[~ok | (w.sum(axis=1) <= 0)] = np.nan
    return t
