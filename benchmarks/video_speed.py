"""``rpgkit video`` speed on the real 720p taiji.mp4, against MediaPipe alone in the same run.

Three figures over the same frames, each the median of several repeats (the machine is shared):

* baseline: MediaPipe Pose alone (model start-up included) on frames decoded beforehand;
* end to end: ``video_to_clip`` (decode in a thread + MediaPipe + fitting: landmarks -> SMPL, IK,
  grounding), i.e. what ``rpgkit video`` does before writing the file;
* fitting alone: ``fit_track`` on the landmark track of the whole clip.

Prints frames/s and the end-to-end/baseline ratio; writes benchmarks/results/video_speed.json.
Target (issue 4): >= 30 frames/s end to end on 720p with 2 cores.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
VIDEO = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data")) / "video" / "taiji.mp4"


def main(frames: int = 150, repeats: int = 3) -> dict:
    from rpgkit.video import FitConfig, FrameRange, VideoReader, fit_track, make_backend, video_to_clip

    if not VIDEO.is_file():
        sys.exit(f"missing {VIDEO} (set RPGKIT_DATA)")
    load_before = os.getloadavg()[0]
    rng = FrameRange(0, frames)
    decoded = [rgb for _, rgb in VideoReader(VIDEO, rng)]
    h, w = decoded[0].shape[:2]

    def mediapipe_only() -> float:
        t0 = time.perf_counter()
        est = make_backend("mediapipe")  # start-up counted, as in the end-to-end run
        for rgb in decoded:
            est(rgb)
        dt = time.perf_counter() - t0
        est.close()
        return len(decoded) / dt

    def end_to_end() -> tuple[float, object]:
        t0 = time.perf_counter()
        run = video_to_clip(VIDEO, rng, FitConfig())
        return frames / (time.perf_counter() - t0), run

    base, e2e, fit_fps = [], [], []
    run = None
    for _ in range(repeats):  # interleaved, so both see the same load from other users of the machine
        base.append(mediapipe_only())
        f, run = end_to_end()
        e2e.append(f)
        t0 = time.perf_counter()
        fit_track(run.fit.track, FitConfig())
        fit_fps.append(frames / (time.perf_counter() - t0))
    res = {
        "video": VIDEO.name, "resolution": f"{w}x{h}", "frames": frames, "repeats": repeats,
        "cpu_count": os.cpu_count(),
        "mediapipe_only_fps_median": statistics.median(base),
        "end_to_end_fps_median": statistics.median(e2e),
        "fitting_only_fps_median": statistics.median(fit_fps),
        "end_to_end_over_mediapipe": statistics.median(e2e) / statistics.median(base),
        "all": {"mediapipe_only": base, "end_to_end": e2e, "fitting_only": fit_fps},
        "detected_frac": float(np.mean(run.fit.track.detected)),
        "load_average_1min": [load_before, os.getloadavg()[0]],  # other users of the 2 cores
    }
    print(f"{VIDEO.name} {w}x{h}, {frames} frames, median of {repeats} "
          f"(load average {res['load_average_1min'][0]:.1f} -> {res['load_average_1min'][1]:.1f} on "
          f"{os.cpu_count()} cores):")
    print(f"  MediaPipe alone (baseline): {res['mediapipe_only_fps_median']:6.1f} frames/s")
    print(f"  rpgkit video end to end:    {res['end_to_end_fps_median']:6.1f} frames/s "
          f"(ratio {res['end_to_end_over_mediapipe']:.2f} of the baseline; target >= 30)")
    print(f"  fitting alone:              {res['fitting_only_fps_median']:6.0f} frames/s")
    out = REPO / "benchmarks" / "results" / "video_speed.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    return res


if __name__ == "__main__":
    main()
