"""``rpgkit video`` speed on 720p, 1080p, 1768x994 and portrait 60 fps inputs, beside MediaPipe alone.

Inputs: the real 720p taiji.mp4 and three made from it once with FFmpeg (``imageio-ffmpeg``'s binary) into
``benchmarks/.cache/``: scaled to 1920x1080 and to 1768x994 (the size of the outdoor clip in issue 18),
and a portrait phone clip, 1080x1920 at 60 fps (a 405x720 window around the performer, scaled up,
every frame with fresh sensor-like noise so none decodes for free), stored landscape with a -90 degree
display rotation as phones do, which the reader turns upright.

Per input, over the same frames, each the median of several interleaved repeats (the machine is shared,
so the 1-minute load average is recorded before and after every input):

* baseline: MediaPipe Pose alone (model start-up included) on whole frames decoded beforehand;
* end to end: ``video_to_clip`` as ``rpgkit video`` runs it (decode in a thread, choose the subject,
  the pose model on a crop that follows the subject, fitting: identity checks, flips, SMPL, IK,
  grounding), i.e. everything before writing the file;
* end to end on whole frames (``subject=None``): the pipeline as it was before the tracker.

Besides wall-clock frames/s it records CPU milliseconds per frame (user + system, all threads of the
process): on a shared machine the wall clock measures the other users as much as rpgkit, the CPU time
much less so. Prints frames/s and the end-to-end/baseline ratio;
writes benchmarks/results/video_speed.json.
Target (issue 18): >= 30 frames/s end to end on each input with 2 cores.
Usage: ``python benchmarks/video_speed.py [frames] [repeats]``.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
TAIJI = DATA / "video" / "taiji.mp4"
CACHE = REPO / "benchmarks" / ".cache"


def _ffmpeg(*args: str) -> None:
    import imageio_ffmpeg

    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-y", *args], check=True)


def make_inputs(frames: int) -> dict[str, Path]:
    """The four benchmark videos (made once, then reused from ``benchmarks/.cache``)."""
    CACHE.mkdir(parents=True, exist_ok=True)
    src = ["-i", str(TAIJI), "-frames:v", str(frames + 10)]
    x264 = ["-c:v", "libx264", "-preset", "medium", "-crf", "20", "-pix_fmt", "yuv420p"]
    out = {"720p": TAIJI, "1080p": CACHE / "taiji_1920x1080.mp4", "1768x994": CACHE / "taiji_1768x994.mp4",
           "portrait_60fps": CACHE / "taiji_portrait_1080x1920_60fps.mp4"}
    for key, size in (("1080p", "1920:1080"), ("1768x994", "1768:994")):
        if not out[key].is_file():
            _ffmpeg(*src, "-vf", f"scale={size}", *x264, str(out[key]))
    if not out["portrait_60fps"].is_file():
        coded = CACHE / "portrait_coded.mp4"  # 1920x1080 as stored by a phone held upright
        n60 = int((frames + 10) * 2.6)
        _ffmpeg("-i", str(TAIJI), "-vf", "crop=405:720:420:0,scale=1080:1920,fps=60,noise=alls=5:allf=t,"
                "transpose=2", "-frames:v", str(n60), "-r", "60", *x264, str(coded))
        _ffmpeg("-display_rotation:v:0", "-90", "-i", str(coded), "-c", "copy", str(out["portrait_60fps"]))
        coded.unlink()
    return out


def bench_one(video: Path, frames: int, repeats: int) -> dict:
    from rpgkit.video import FitConfig, FrameRange, VideoReader, make_backend, video_to_clip
    from rpgkit.video.report import trust_figures

    load_before = os.getloadavg()[0]
    rng = FrameRange(0, frames)
    decoded = [rgb for _, rgb in VideoReader(video, rng)]
    h, w = decoded[0].shape[:2]

    def mediapipe_only() -> tuple[float, float]:
        t0, c0 = time.perf_counter(), _cpu_s()
        est = make_backend("mediapipe")  # start-up counted, as in the end-to-end run
        for rgb in decoded:
            est(rgb)
        dt, dc = time.perf_counter() - t0, _cpu_s() - c0
        est.close()
        return len(decoded) / dt, 1e3 * dc / len(decoded)

    def end_to_end(subject) -> tuple[float, float, object]:
        t0, c0 = time.perf_counter(), _cpu_s()
        run = video_to_clip(video, rng, FitConfig(), **({} if subject == "auto" else {"subject": None}))
        return frames / (time.perf_counter() - t0), 1e3 * (_cpu_s() - c0) / frames, run

    base, e2e, whole, cpu = [], [], [], {"mediapipe_only": [], "end_to_end": [], "end_to_end_whole_frames": []}
    run = None
    for _ in range(repeats):  # interleaved, so all see the same load from other users of the machine
        f, c = mediapipe_only()
        base.append(f)
        cpu["mediapipe_only"].append(c)
        f, c, run = end_to_end("auto")
        e2e.append(f)
        cpu["end_to_end"].append(c)
        f, c, _ = end_to_end(None)
        whole.append(f)
        cpu["end_to_end_whole_frames"].append(c)
    trust = trust_figures(run.fit)
    return {
        "video": video.name, "resolution": f"{w}x{h}", "fps": VideoReader(video).info.fps, "frames": frames,
        "repeats": repeats,
        "mediapipe_only_fps_median": statistics.median(base),
        "end_to_end_fps_median": statistics.median(e2e),
        "end_to_end_whole_frames_fps_median": statistics.median(whole),
        "end_to_end_over_mediapipe": statistics.median(e2e) / statistics.median(base),
        "cpu_ms_per_frame_median": {k: statistics.median(v) for k, v in cpu.items()},
        "all": {"mediapipe_only": base, "end_to_end": e2e, "end_to_end_whole_frames": whole, "cpu_ms": cpu},
        "detected_frac": float(np.mean(run.fit.track.detected)),
        "lost_frames": trust["lost_frames"], "subject_switches": trust["subject_switches"],
        "load_average_1min": [load_before, os.getloadavg()[0]],  # other users of the 2 cores
    }


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main(frames: int = 150, repeats: int = 3) -> dict:
    if not TAIJI.is_file():
        sys.exit(f"missing {TAIJI} (set RPGKIT_DATA)")
    inputs = make_inputs(frames)
    res = {"cpu_count": os.cpu_count(), "inputs": {}}
    print(f"median of {repeats}, {frames} frames each, {os.cpu_count()} cores:")
    for key, path in inputs.items():
        r = bench_one(path, frames, repeats)
        res["inputs"][key] = r
        print(f"  {key:15s} {r['resolution']:>10s} {r['fps']:5.1f} fps: MediaPipe alone "
              f"{r['mediapipe_only_fps_median']:5.1f}"
              f" | end to end {r['end_to_end_fps_median']:5.1f} (ratio {r['end_to_end_over_mediapipe']:.2f}; "
              f"whole frames {r['end_to_end_whole_frames_fps_median']:5.1f}) frames/s; CPU ms/frame "
              f"{r['cpu_ms_per_frame_median']['mediapipe_only']:.0f} | {r['cpu_ms_per_frame_median']['end_to_end']:.0f}"
              f" | {r['cpu_ms_per_frame_median']['end_to_end_whole_frames']:.0f}; load "
              f"{r['load_average_1min'][0]:.1f} -> {r['load_average_1min'][1]:.1f}", flush=True)
    out = REPO / "benchmarks" / "results" / "video_speed.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    return res


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
