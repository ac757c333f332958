"""MotionLib query throughput: env-queries per second for 4096 envs, current frame + 2 future frames.

One env-query = the full reference state of one env at its current time plus 2 future frames
(``query`` + ``query_future(steps=(1, 2))``), i.e. what a tracking env reads per control step.
Motions: the real PBHC + ASAP clips from ``../shared/data`` (RPGKIT_DATA), else a synthetic clip.

Baseline measured in the same run: a naive per-env numpy loop (find the frame pair, lerp the vectors,
slerp each quaternion with scipy-free numpy) over a few hundred envs, the way a straightforward
implementation would do it. Prints medians of repeats and writes benchmarks/results/motionlib_query.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

# On a shared machine (load above the core count) busy-waiting OpenMP threads fight the other jobs
# and a 2-thread run gets slower than a 1-thread one; passive waiting keeps the figure meaningful.
# It must be set before torch is imported.
if os.getloadavg()[0] > (os.cpu_count() or 1):
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from rpgkit.motionlib import MotionLib, RobotMotion  # noqa: E402
from rpgkit.robot import g1  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def _motions() -> tuple[list, str]:
    data = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
    files = sorted((data / "pbhc").glob("*.pkl")) + sorted((data / "asap" / "g1").glob("*.pkl"))
    if files:
        return files, f"{len(files)} real clips (PBHC + ASAP)"
    T = 300
    t = np.arange(T) / 30.0
    q = 0.3 * np.sin(t)[:, None] * np.ones((1, 23))
    m = RobotMotion(fps=30.0, robot="g1_23dof", joint_names=g1.JOINT_NAMES_23, joint_pos=q,
                    root_pos=np.tile([0.0, 0.0, 0.8], (T, 1)), root_quat=np.tile([1.0, 0, 0, 0], (T, 1)))
    return [m], "1 synthetic clip (real data not found)"


def _slerp_np(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + a * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - a) * th) * q0 + np.sin(a * th) * q1) / np.sin(th)


class NaiveLib:
    """Per-env Python loop over numpy arrays: the baseline."""

    def __init__(self, lib: MotionLib) -> None:
        self.frames = []
        for m in lib.motions:
            self.frames.append(dict(fps=m.fps, T=m.num_frames, root_pos=m.root_pos, root_quat=m.root_quat,
                                    joint_pos=m.joint_pos, body_pos=m.body_pos_w, body_quat=m.body_quat_w,
                                    joint_vel=np.gradient(m.joint_pos, 1 / m.fps, axis=0),
                                    body_vel=np.gradient(m.body_pos_w, 1 / m.fps, axis=0)))

    def query_one(self, mid: int, t: float) -> dict:
        f = self.frames[mid]
        length = (f["T"] - 1) / f["fps"]
        t = min(max(t, 0.0), length)
        x = t * f["fps"]
        i = min(int(np.floor(x)), f["T"] - 2)
        a = x - i
        out = {k: (1 - a) * f[k][i] + a * f[k][i + 1] for k in ("root_pos", "joint_pos", "joint_vel",
                                                               "body_pos", "body_vel")}
        out["root_quat"] = _slerp_np(f["root_quat"][i], f["root_quat"][i + 1], a)
        out["body_quat"] = np.stack([_slerp_np(f["body_quat"][i, b], f["body_quat"][i + 1, b], a)
                                     for b in range(f["body_quat"].shape[1])])
        return out

    def step(self, ids: np.ndarray, times: np.ndarray, dt: float = 0.02) -> list:
        return [[self.query_one(int(m), float(t) + k * dt) for k in (0, 1, 2)] for m, t in zip(ids, times, strict=True)]


def _median_rate(fn, n_envs: int, repeats: int, inner: int) -> tuple[float, float, list[float]]:
    """Median env-queries per wall-clock second and per CPU second of this process (the latter is
    what the work costs when the machine is shared with other jobs)."""
    fn()  # warm-up
    rates, cpu_rates = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(inner):
            fn()
        rates.append(n_envs * inner / (time.perf_counter() - t0))
        cpu_rates.append(n_envs * inner / max(time.process_time() - c0, 1e-9))
    return statistics.median(rates), statistics.median(cpu_rates), rates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=4096)
    ap.add_argument("--baseline-envs", type=int, default=256)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "motionlib_query.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    source, what = _motions()
    t0 = time.perf_counter()
    lib = MotionLib.load(source, robot="g1_23dof")
    load_s = time.perf_counter() - t0
    g = torch.Generator().manual_seed(0)
    ids = lib.sample_motions(args.envs, generator=g)
    times = lib.sample_times(ids, generator=g)

    def ours() -> None:
        lib.query(ids, times)
        lib.query_future(ids, times, steps=(1, 2), dt=0.02)

    def ours_future_only() -> None:
        lib.query_future(ids, times, steps=(1, 2), dt=0.02)

    naive = NaiveLib(lib)
    b_ids, b_times = ids[: args.baseline_envs].numpy(), times[: args.baseline_envs].numpy()
    load0 = os.getloadavg()[0]
    rate, cpu_rate, rates = _median_rate(ours, args.envs, args.repeats, inner=20)
    rate_f, _, _ = _median_rate(ours_future_only, args.envs, args.repeats, inner=20)
    base, cpu_base, base_rates = _median_rate(lambda: naive.step(b_ids, b_times), args.baseline_envs,
                                              max(3, args.repeats // 3), 1)
    load = max(load0, os.getloadavg()[0])

    print(f"motions: {what}; {lib.num_motions} motions, {int(lib.num_frames.sum())} frames, load {load_s:.2f} s")
    print(f"torch threads: {torch.get_num_threads()}, device: cpu, dtype: {lib.dtype}, slerp series order "
          f"{lib._slerp_order}; load average {load:.1f} on {os.cpu_count()} cores; "
          f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'default')}")
    print(f"MotionLib   {args.envs} envs, current + 2 future frames: {rate / 1e6:.2f} M env-queries/s wall "
          f"(median of {args.repeats}; {args.envs / rate * 1e3:.2f} ms per step), {cpu_rate / 1e6:.2f} M per CPU-s")
    print(f"MotionLib   {args.envs} envs, query_future(steps=(1, 2)) only: {rate_f / 1e6:.2f} M env-queries/s wall")
    print(f"baseline    naive per-env numpy loop, {args.baseline_envs} envs: {base / 1e3:.2f} k env-queries/s wall, "
          f"{cpu_base / 1e3:.2f} k per CPU-s")
    verdict = "met" if rate >= 1e6 else "NOT met"
    print(f"ratio       {rate / base:.0f}x the baseline (wall), {cpu_rate / cpu_base:.0f}x (CPU); "
          f"goal >= 1 M env-queries/s wall: {verdict}")
    if load > os.cpu_count():
        print(f"note        the machine is shared (load {load:.1f} > {os.cpu_count()} cores): wall-clock figures "
              "are lower bounds; per-CPU-second figures show the cost of the work itself")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        "motions": what, "envs": args.envs, "threads": torch.get_num_threads(),
        "load_average": load, "cores": os.cpu_count(), "slerp_series_order": lib._slerp_order,
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "default"),
        "env_queries_per_s_median": rate, "env_queries_per_s_all": rates,
        "env_queries_per_cpu_s_median": cpu_rate, "baseline_env_queries_per_cpu_s_median": cpu_base,
        "future_only_env_queries_per_s_median": rate_f,
        "baseline_envs": args.baseline_envs, "baseline_env_queries_per_s_median": base,
        "baseline_all": base_rates, "ratio": rate / base, "goal_met": rate >= 1e6,
    }, indent=2) + "\n")


if __name__ == "__main__":
    main()
