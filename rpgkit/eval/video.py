"""Record sim2sim rollouts to one MP4 (MuJoCo offscreen rendering; set ``MUJOCO_GL=egl`` headless)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from rpgkit.atomic import atomic_path


class RolloutVideo:
    """Collects frames from several rollouts (one ``recorder(label)`` per rollout) and writes an MP4.

    A tracking camera follows the pelvis from the side; every rollout gets its label burnt into the
    top-left corner so the segments of the video can be told apart.
    """

    def __init__(self, path: str | Path, width: int = 640, height: int = 360, every: int = 2,
                 control_hz: float = 50.0) -> None:
        self.path = Path(path)
        self.width, self.height, self.every = width, height, every
        self.fps = control_hz / every  # real time: one frame every ``every`` control steps
        self.frames: list[np.ndarray] = []
        self._renderer = None
        self._label = ""

    def recorder(self, label: str):
        """A callable for :meth:`Sim2SimRunner.run` that renders every control step."""
        self._label = label

        def record(model: mujoco.MjModel, data: mujoco.MjData, step: int) -> None:
            if step % self.every:
                return
            if self._renderer is None:
                self._renderer = mujoco.Renderer(model, self.height, self.width)
                self._camera = mujoco.MjvCamera()
                self._camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
                self._camera.trackbodyid = 1
                self._camera.distance, self._camera.elevation, self._camera.azimuth = 3.0, -10.0, 90.0
            self._renderer.update_scene(data, self._camera)
            frame = self._renderer.render().copy()
            self.frames.append(_burn_label(frame, self._label))

        return record

    def write(self) -> Path | None:
        """Write the MP4 (temp file + rename); None when nothing was recorded."""
        if not self.frames:
            return None
        import imageio.v2 as imageio

        with atomic_path(self.path) as tmp, imageio.get_writer(tmp, fps=self.fps, codec="libx264",
                                                                macro_block_size=8) as w:
            for f in self.frames:
                w.append_data(f)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        return self.path


def _burn_label(frame: np.ndarray, label: str) -> np.ndarray:
    try:
        import cv2
    except ImportError:  # labels are a convenience
        return frame
    cv2.putText(frame, label, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA)
    return frame
