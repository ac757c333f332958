"""Env-steps/s of the MJX backend (``rpgkit.sim.mjx_backend.MjxSim``) against ``MujocoCpuSim`` in the same run.

Env step = one 50 Hz control step (4 physics steps) of one G1 world of the training model, standing under
its PD hold, the env's hot path: ``step`` with torch targets plus the state read back into torch
(``as_tensor``; on a GPU that is DLPack, no copy). For each world count: the CPU backend on all cores and
MJX on ``--device`` (``cuda``: the GPU; ``cpu``: JAX's CPU device). Compile time is reported apart and not
counted. Figures are medians of ``--repeats`` runs; the ratio is MJX over CPU MuJoCo at the same world
count. Writes benchmarks/results/mjx_throughput.json (``--out``).

    .venv/bin/python benchmarks/mjx_throughput.py --device cuda --worlds 1024 4096
    .venv/bin/python benchmarks/mjx_throughput.py --device cpu --worlds 64 --steps 5   # the CPU record
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np
import torch

from rpgkit.robot import load_robot
from rpgkit.sim import MujocoCpuSim, as_tensor

REPO = Path(__file__).resolve().parents[1]
READ = ("root_pos", "root_quat", "root_lin_vel", "root_ang_vel", "joint_pos", "joint_vel", "body_pos", "body_quat",
        "body_lin_vel", "body_ang_vel", "joint_torque", "foot_force")


def rate(sim, device: str, steps: int, sync) -> float:
    targets = torch.as_tensor(np.tile(sim.robot.default_joint_pos, (sim.num_worlds, 1)), dtype=torch.float32,
                              device=device)
    sim.reset(np.arange(sim.num_worlds))
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step(targets)
        for k in READ:  # the env's read-back into torch (DLPack views for MJX, conversions for numpy)
            as_tensor(getattr(sim, k), device)
    sync(sim)
    return sim.num_worlds * steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="cuda", help="cuda or cpu (where MJX and the torch tensors live)")
    ap.add_argument("--worlds", type=int, nargs="+", default=[1024, 4096])
    ap.add_argument("--steps", type=int, default=50, help="control steps per timed run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cpu-threads", type=int, default=None, help="MujocoCpuSim threads (default: all cores)")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks/results/mjx_throughput.json")
    args = ap.parse_args()
    from rpgkit.sim.mjx_backend import MjxSim, import_mjx

    jax, _ = import_mjx()
    robot = load_robot("g1_23dof", gains="pbhc", default_pose="pbhc", self_collision=True)
    uptime = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    print(f"uptime: {uptime}")
    torch_device = args.device if args.device == "cpu" else "cuda:0"

    def sync(sim):  # wait for the device: the last step's JAX program and torch's work on the state
        if isinstance(sim, MjxSim):
            jax.block_until_ready(sim.root_pos)
        if torch_device.startswith("cuda"):
            torch.cuda.synchronize()

    results = []
    for n in args.worlds:
        cpu = MujocoCpuSim(robot, n, num_threads=args.cpu_threads)
        cpu_rates = [rate(cpu, torch_device, args.steps, sync) for _ in range(args.repeats)]
        cpu.close()
        t0 = time.perf_counter()
        sim = MjxSim(robot, n, device=args.device)
        sim.step(np.tile(robot.default_joint_pos, (n, 1)))
        jax.block_until_ready(sim.root_pos)
        compile_s = time.perf_counter() - t0
        mjx_rates = [rate(sim, torch_device, args.steps, sync) for _ in range(args.repeats)]
        r = {
            "worlds": n,
            "cpu_env_steps_per_s": statistics.median(cpu_rates),
            "mjx_env_steps_per_s": statistics.median(mjx_rates),
            "mjx_first_step_s": compile_s,
        }
        r["ratio"] = r["mjx_env_steps_per_s"] / r["cpu_env_steps_per_s"]
        results.append(r)
        print(f"{n:6d} worlds, median of {args.repeats}: CPU MuJoCo ({cpu.num_threads} threads) "
              f"{r['cpu_env_steps_per_s']:9.0f} env-steps/s | MJX on {sim.device} {r['mjx_env_steps_per_s']:9.0f} "
              f"env-steps/s | ratio {r['ratio']:.2f} | MJX compile + first step {compile_s:.0f} s", flush=True)
    load = os.getloadavg()[0]
    print(f"1-min load average {load:.1f} on {os.cpu_count()} cores")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"device": str(jax.devices()[0]) if args.device != "cpu" else "cpu",
                                    "uptime": uptime, "load_average": load, "cpu_count": os.cpu_count(),
                                    "steps": args.steps, "repeats": args.repeats, "results": results}, indent=2))


if __name__ == "__main__":
    main()
