"""Throughput of ``rpgkit.sim.MujocoCpuSim`` against the raw ``mj_step`` limit measured in the same run.

Env step = one 50 Hz control step = ``decimation`` (4) physics steps of one G1 world (training model:
no meshes, self-collision capsules, tracking sensors). Printed for 1 and 2 threads:

* raw limit: ``mj_step(m, d, nstep=...)`` in C on one MjData per worker process (no Python, no state
  copies), converted to env-steps/s;
* ``rollout`` (the implementation): ``MujocoCpuSim.step`` on N worlds = one ``mujoco.rollout`` call;
* ``threadpool`` (the alternative): a Python ``ThreadPoolExecutor`` with one persistent MjData per world,
  each worker stepping its chunk with ``mj_step`` (which holds the GIL, so this does not scale).

Every figure is the median of ``--repeats`` runs; the ratio column is against the raw limit with the
same thread count. Writes benchmarks/results/sim_throughput.json.

    .venv/bin/python benchmarks/sim_throughput.py --worlds 64 --steps 100 --repeats 5
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import statistics
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np

from rpgkit.robot import load_robot
from rpgkit.sim import MujocoCpuSim, build_sim_model

REPO = Path(__file__).resolve().parents[1]


def _raw_worker(seconds: float, queue) -> None:
    robot = load_robot("g1_23dof", gains="hold", default_pose="pbhc", self_collision=True)
    m, layout = build_sim_model(robot)
    d = mujoco.MjData(m)
    n, count = 400, 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        mujoco.mj_resetDataKeyframe(m, d, 0)  # stay in the standing regime (same contacts as below)
        d.ctrl[layout.actuator] = robot.default_joint_pos
        mujoco.mj_step(m, d, nstep=n)
        count += n
    queue.put(count / (time.perf_counter() - t0))


def raw_limit(decimation: int, workers: int, seconds: float) -> float:
    """Env-steps/s of ``workers`` processes each running mj_step in C on its own standing robot
    (processes, because the Python bindings' ``mj_step`` holds the GIL)."""
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    ps = [ctx.Process(target=_raw_worker, args=(seconds, q)) for _ in range(workers)]
    for p in ps:
        p.start()
    rates = [q.get() for _ in ps]
    for p in ps:
        p.join()
    return sum(rates) / decimation


def rollout_rate(sim: MujocoCpuSim, steps: int) -> float:
    targets = np.tile(sim.robot.default_joint_pos, (sim.num_worlds, 1))
    ids = np.arange(sim.num_worlds)
    sim._set_qpos_qvel(ids, np.tile(sim.nominal.qpos0, (sim.num_worlds, 1)) * 0 + _standing(sim),
                       np.zeros((sim.num_worlds, sim.nominal.nv)))
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step(targets)
    return sim.num_worlds * steps / (time.perf_counter() - t0)


def _standing(sim: MujocoCpuSim) -> np.ndarray:
    from rpgkit.robot import default_qpos

    return default_qpos(sim.robot)


def threadpool_rate(sim: MujocoCpuSim, threads: int, steps: int) -> float:
    m = sim.nominal
    datas = []
    for _ in range(sim.num_worlds):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.ctrl[sim.layout.actuator] = sim.robot.default_joint_pos
        datas.append(d)
    chunks = np.array_split(np.arange(sim.num_worlds), threads)

    def work(ids) -> None:
        for i in ids:
            mujoco.mj_step(m, datas[i], nstep=sim.decimation)

    with ThreadPoolExecutor(threads) as pool:
        t0 = time.perf_counter()
        for _ in range(steps):
            list(pool.map(work, chunks))
        return sim.num_worlds * steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", type=int, default=64)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    robot = load_robot("g1_23dof", gains="hold", default_pose="pbhc", self_collision=True)
    results = {}
    for threads in (1, 2):
        sim = MujocoCpuSim(robot, args.worlds, num_threads=threads)
        raw, roll, pool = [], [], []
        for _ in range(args.repeats):
            raw.append(raw_limit(sim.decimation, threads, seconds=1.0))
            roll.append(rollout_rate(sim, args.steps))
            pool.append(threadpool_rate(sim, threads, args.steps))
        sim.close()
        r = {"raw_limit": statistics.median(raw), "rollout": statistics.median(roll),
             "threadpool": statistics.median(pool)}
        r["rollout_ratio"] = r["rollout"] / r["raw_limit"]
        r["threadpool_ratio"] = r["threadpool"] / r["raw_limit"]
        results[f"{threads}_threads"] = r
        print(f"{threads} thread(s), {args.worlds} worlds, median of {args.repeats}: raw mj_step limit "
              f"{r['raw_limit']:8.0f} env-steps/s | rollout {r['rollout']:8.0f} ({r['rollout_ratio']:.0%}) | "
              f"threadpool {r['threadpool']:8.0f} ({r['threadpool_ratio']:.0%})")
    out = REPO / "benchmarks/results/sim_throughput.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()[0]
    print(f"1-min load average {load:.1f} on {os.cpu_count()} cores (figures are only comparable on an idle machine)")
    out.write_text(json.dumps({"worlds": args.worlds, "decimation": 4, "load_average": load,
                               "cpu_count": os.cpu_count(), "results": results}, indent=2))


if __name__ == "__main__":
    main()
