"""A pose backend that runs a user-supplied ONNX model (onnxruntime, CPU).

rpgkit ships no such model (none with a permissive licence and bundled weights exists on PyPI, see
the issue); this backend is the seam for one. The model must follow this contract:

* one input: an RGB image, float32 in [0, 1], ``(1, H, W, 3)`` or ``(1, 3, H, W)`` (read from the
  model; dynamic sizes default to 256 x 256). The frame is letterboxed (aspect kept, padded) to H x W.
* outputs, by name:
  ``image_landmarks`` ``(1, 33, >=2)`` BlazePose-33 x, y normalised to the model input ([0, 1]);
  ``world_landmarks`` ``(1, 33, 3)`` metres, camera axes (x right, y down, z away), origin at the
  hip midpoint; optional ``visibility`` ``(1, 33)`` in [0, 1] (default 1); optional ``score``
  (any shape, first value) person presence in [0, 1]: below ``min_score`` means nobody found.

Wrap another estimator (e.g. a 2D keypoint model plus a lifter) into this contract with a few ONNX
nodes, then: ``rpgkit video clip.mp4 --backend onnx --model pose.onnx -o clip.npz``.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.video.pose import Landmarks33

REQUIRED_OUTPUTS = ("image_landmarks", "world_landmarks")


class OnnxPose:
    """Runs an ONNX pose model that follows the module's contract, one frame at a time."""

    name = "onnx"

    def __init__(self, model: str | os.PathLike | None = None, min_score: float = 0.5, threads: int = 1) -> None:
        import onnxruntime as ort

        if model is None:
            raise RpgkitError("the onnx pose backend needs a model file (--model FILE.onnx)")
        path = Path(model)
        if not path.is_file():
            raise RpgkitError(f"{path}: no such ONNX model file")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        try:
            self._sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own types for bad files
            raise RpgkitError(f"{path}: onnxruntime cannot load this model ({exc})") from None
        outs = [o.name for o in self._sess.get_outputs()]
        missing = [n for n in REQUIRED_OUTPUTS if n not in outs]
        if missing:
            raise RpgkitError(f"{path}: model outputs {outs} lack {missing}; the onnx backend needs "
                              f"{list(REQUIRED_OUTPUTS)} (+ optional visibility, score)")
        inp = self._sess.get_inputs()
        if len(inp) != 1 or len(inp[0].shape) != 4:
            raise RpgkitError(f"{path}: expected one 4-D image input, got {[(i.name, i.shape) for i in inp]}")
        shape = inp[0].shape
        self._nchw = shape[1] == 3
        hw = shape[2:4] if self._nchw else shape[1:3]
        self._h, self._w = (int(d) if isinstance(d, int) and d > 0 else 256 for d in hw)
        self._input = inp[0].name
        self._outputs = [n for n in (*REQUIRED_OUTPUTS, "visibility", "score") if n in outs]
        self.min_score = min_score
        self.path = path

    def __call__(self, rgb: np.ndarray) -> Landmarks33 | None:
        h, w = rgb.shape[:2]
        s = min(self._w / w, self._h / h)
        nw, nh = max(1, round(w * s)), max(1, round(h * s))
        x0, y0 = (self._w - nw) // 2, (self._h - nh) // 2
        canvas = np.zeros((self._h, self._w, 3), np.float32)
        canvas[y0:y0 + nh, x0:x0 + nw] = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_AREA) / 255.0
        x = canvas.transpose(2, 0, 1)[None] if self._nchw else canvas[None]
        res = dict(zip(self._outputs, self._sess.run(self._outputs, {self._input: x}), strict=True))
        if "score" in res and float(np.ravel(res["score"])[0]) < self.min_score:
            return None
        img = np.asarray(res["image_landmarks"], np.float64).reshape(33, -1)[:, :2]
        px = np.stack([(img[:, 0] * self._w - x0) / s, (img[:, 1] * self._h - y0) / s], axis=1)
        world = np.asarray(res["world_landmarks"], np.float64).reshape(33, 3)
        vis = np.asarray(res["visibility"], np.float64).reshape(33) if "visibility" in res else np.ones(33)
        return Landmarks33(px, world, np.clip(vis, 0.0, 1.0))

    def close(self) -> None:
        pass
