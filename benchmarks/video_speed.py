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


class MachineLoad:
    """What the other users of the machine did while a measurement ran: their CPU, in cores (from
    /proc/stat's busy time minus this process's), the load average and ``uptime``, and the busiest
    other processes (``ps``)."""

    def __init__(self) -> None:
        self.t0, self.busy0, self.own0 = time.perf_counter(), _busy_s(), _cpu_s()
        self.before = _machine_text()

    def done(self) -> dict:
        dt = time.perf_counter() - self.t0
        others = (_busy_s() - self.busy0 - (_cpu_s() - self.own0)) / dt if dt > 0 else float("nan")
        return {"other_processes_cpu_cores": round(others, 2), "before": self.before, "after": _machine_text()}


def _busy_s() -> float:
    """Seconds of CPU time the whole machine has spent busy (all cores), from /proc/stat."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    idle = v[3] + (v[4] if len(v) > 4 else 0)  # idle + iowait
    return (sum(v[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def _machine_text() -> dict:
    up = subprocess.run(["uptime"], check=True, capture_output=True, text=True).stdout.strip()
    ps = subprocess.run(["ps", "-eo", "pid,ni,pcpu,etime,comm", "--sort=-pcpu"], check=True, capture_output=True,
                        text=True).stdout.splitlines()
    me = str(os.getpid())
    return {"uptime": up, "busiest_processes": [ln.strip() for ln in ps[1:7] if ln.split()[0] != me][:5]}


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def bench_one(video: Path, frames: int, repeats: int) -> dict:
    from rpgkit.video import FitConfig, FrameRange, VideoReader, make_backend, video_to_clip
    from rpgkit.video.report import trust_figures

    load = MachineLoad()
    rng = FrameRange(0, frames)
    decoded = [rgb for _, rgb in VideoReader(video, rng)]
    h, w = decoded[0].shape[:2]
    make_backend("mediapipe").close()  # the first one in a process also imports MediaPipe: not timed

    def mediapipe_only() -> tuple[float, float]:
        t0, c0 = time.perf_counter(), _cpu_s()
        est = make_backend("mediapipe")  # start-up counted, as in the end-to-end run
        for rgb in decoded:
            est(rgb)
        dt, dc = time.perf_counter() - t0, _cpu_s() - c0
        est.close()
        return len(decoded) / dt, 1e3 * dc / len(decoded)

    def decode_only() -> float:
        """CPU ms/frame of decoding as the tracked run decodes (BGR, as stored): its decoding thread's work."""
        reader = VideoReader(video, rng)
        rot = reader.info.rotation_deg in (90, 180, 270)
        c0 = _cpu_s()
        for _ in reader.reformatted(bgr=True, upright=not rot):
            pass
        return 1e3 * (_cpu_s() - c0) / frames

    def end_to_end(subject) -> tuple[float, float, object]:
        t0, c0 = time.perf_counter(), _cpu_s()
        run = video_to_clip(video, rng, FitConfig(), **({} if subject == "auto" else {"subject": None}))
        return frames / (time.perf_counter() - t0), 1e3 * (_cpu_s() - c0) / frames, run

    base, e2e, whole = [], [], []
    cpu = {"mediapipe_only": [], "end_to_end": [], "end_to_end_whole_frames": [], "decode_only": []}
    run = None
    for _ in range(repeats):  # interleaved, so all see the same load from other users of the machine
        f, c = mediapipe_only()
        base.append(f)
        cpu["mediapipe_only"].append(c)
        cpu["decode_only"].append(decode_only())
        f, c, run = end_to_end("auto")
        e2e.append(f)
        cpu["end_to_end"].append(c)
        f, c, _ = end_to_end(None)
        whole.append(f)
        cpu["end_to_end_whole_frames"].append(c)
    trust = trust_figures(run.fit)
    med = {k: statistics.median(v) for k, v in cpu.items()}
    # the decoding thread runs beside the pose model: with 2 free cores a frame takes the longer of
    # the rest (pose model, tracker, fit: one after the other) and half of all the work
    serial = med["end_to_end"] - med["decode_only"]
    two_core = max(serial, med["end_to_end"] / 2)
    return {
        "video": video.name, "resolution": f"{w}x{h}", "fps": VideoReader(video).info.fps, "frames": frames,
        "repeats": repeats,
        "mediapipe_only_fps_median": statistics.median(base),
        "end_to_end_fps_median": statistics.median(e2e),
        "end_to_end_whole_frames_fps_median": statistics.median(whole),
        "end_to_end_over_mediapipe": statistics.median(e2e) / statistics.median(base),
        "cpu_ms_per_frame_median": med,
        "end_to_end_serial_cpu_ms_per_frame": serial,
        "end_to_end_over_mediapipe_2_free_cores": med["mediapipe_only"] / two_core,
        "all": {"mediapipe_only": base, "end_to_end": e2e, "end_to_end_whole_frames": whole, "cpu_ms": cpu},
        "detected_frac": float(np.mean(run.fit.track.detected)),
        "lost_frames": trust["lost_frames"], "subject_switches": trust["subject_switches"],
        "machine": load.done(),  # the other users of the 2 cores
    }


def main(frames: int = 150, repeats: int = 3, only: tuple[str, ...] = ()) -> dict:
    if not TAIJI.is_file():
        sys.exit(f"missing {TAIJI} (set RPGKIT_DATA)")
    inputs = make_inputs(frames)
    res = {"cpu_count": os.cpu_count(), "inputs": {}}
    print(f"median of {repeats}, {frames} frames each, {os.cpu_count()} cores:")
    for key, path in inputs.items():
        if only and key not in only:
            continue
        r = bench_one(path, frames, repeats)
        res["inputs"][key] = r
        c, m = r["cpu_ms_per_frame_median"], r["machine"]
        print(f"  {key:15s} {r['resolution']:>10s} {r['fps']:5.1f} fps: MediaPipe alone "
              f"{r['mediapipe_only_fps_median']:5.1f} | end to end {r['end_to_end_fps_median']:5.1f} (ratio "
              f"{r['end_to_end_over_mediapipe']:.2f}; whole frames {r['end_to_end_whole_frames_fps_median']:5.1f}) "
              f"frames/s; CPU ms/frame: MediaPipe {c['mediapipe_only']:.0f} | end to end {c['end_to_end']:.0f} "
              f"(decoding {c['decode_only']:.0f}, the rest {r['end_to_end_serial_cpu_ms_per_frame']:.0f}) | whole "
              f"frames {c['end_to_end_whole_frames']:.0f}; with 2 free cores end to end runs at "
              f"{r['end_to_end_over_mediapipe_2_free_cores']:.2f} x MediaPipe alone; other processes "
              f"{m['other_processes_cpu_cores']:.2f} cores, {m['after']['uptime']}", flush=True)
    out = REPO / "benchmarks" / "results" / "video_speed.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    old = json.loads(out.read_text()) if out.is_file() and only else {"inputs": {}}
    res["inputs"] = {**old.get("inputs", {}), **res["inputs"]}
    out.write_text(json.dumps(res, indent=2) + "\n")
    return res


if __name__ == "__main__":
    # python benchmarks/video_speed.py [frames] [repeats] [input ...]   (inputs: 720p 1080p 1768x994 portrait_60fps)
    nums = [int(a) for a in sys.argv[1:3]]
    main(*nums, only=tuple(sys.argv[3:]))
