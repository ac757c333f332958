"""Speed of the sim2sim evaluator: transition trials per second, worker processes vs the single-world loop.

Workload: Table II trials of ASAP's released kick / jump_forward experts (hard switching between
them, 1 kHz physics, explicit PD loop, n trials per pair). The same trials are run by the
single-world loop in this process (``workers=1``, the baseline) and by ``--workers`` spawned worker
processes (their start-up included); both must give the same success rates. A second figure is the
runner's real-time factor on a standing clip with the ``hold`` policy, against the same physics with
MuJoCo's built-in position servos (``mj_step`` with ``nstep``, no Python in the inner loop). Medians
over repetitions; ``uptime`` is recorded (the machine may be shared).

    .venv/bin/python benchmarks/eval_runner_speed.py [--n 20] [--workers 2] [--reps 1]
writes benchmarks/results/eval_runner_speed.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import mujoco
import numpy as np

from rpgkit.atomic import write_text_atomic
from rpgkit.eval.evaluate import Skill, evaluate, parse_method
from rpgkit.eval.sim2sim import Schedule, Sim2SimConfig, Sim2SimRunner
from rpgkit.eval.trials import default_workers
from rpgkit.motionlib import RobotMotion
from rpgkit.policy.interface import ReferenceHoldPolicy
from rpgkit.robot import load_robot
from rpgkit.tracking.reference import ReferenceClip

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
CLIP = "asap/g1/0-motions_raw_tairantestbed_smpl_video_{}_level1_filter_amass.pkl"


def uptime() -> str:
    return subprocess.run(["uptime"], check=False, capture_output=True, text=True).stdout.strip()


def standing_clip(seconds: float) -> ReferenceClip:
    robot = load_robot("g1_23dof")
    T = int(seconds * 50) + 1
    m = RobotMotion(50.0, "g1_23dof", robot.joint_names, np.tile(robot.default_joint_pos, (T, 1)),
                    np.tile([0.0, 0.0, 0.8], (T, 1)), np.tile([1.0, 0, 0, 0], (T, 1)))
    return ReferenceClip(m, robot)


def servo_baseline_seconds(sim_dt: float, seconds: float) -> float:
    robot = load_robot("g1_23dof", gains="hold", actuator="position", sim_dt=sim_dt)
    m = robot.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = m.key_qpos[0]
    d.ctrl[robot.mj_indices().actuator] = robot.default_joint_pos
    t0 = time.perf_counter()
    for _ in range(int(seconds / 0.02)):
        mujoco.mj_step(m, d, nstep=round(0.02 / sim_dt))
    return time.perf_counter() - t0


def real_time_factor(reps: int, seconds: float = 4.0) -> dict:
    clip = standing_clip(seconds)
    runner = Sim2SimRunner([clip], Sim2SimConfig(sim_dt=0.001))
    ours, base = [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        r = runner.run(ReferenceHoldPolicy(), Schedule((0,)))
        ours.append(time.perf_counter() - t0)
        base.append(servo_baseline_seconds(0.001, seconds))
    assert not r.fell
    med, med_b = float(np.median(ours)), float(np.median(base))
    return {"sim_seconds": seconds, "runner_wall_s_median": med, "servo_baseline_wall_s_median": med_b,
            "runner_real_time_factor": seconds / med, "ratio_runner_to_servo_baseline": med / med_b}


def trials_per_second(n: int, workers: int, reps: int) -> dict:
    skills = [Skill("kick", DATA / CLIP.format("kick")), Skill("jump_forward", DATA / CLIP.format("jump_forward"))]
    spec = ",".join(f"asap:{DATA}/asap/policies/mimic_{s}_level1.onnx" for s in ("kick", "jump_forward"))
    method = parse_method(f"asap={spec}", [s.name for s in skills])
    trials = len(skills) ** 2 * n
    out: dict = {"trials": trials, "n_per_pair": n, "workers": workers}
    rates = {}
    for label, k in (("single_world_loop", 1), ("workers", workers)):
        walls = []
        for _ in range(reps):
            t0 = time.perf_counter()
            ev = evaluate([method], skills, ("success",), n=n, keep_rollouts=False, workers=k)
            walls.append(time.perf_counter() - t0)
        rates[label] = ev.success["asap"]
        wall = float(np.median(walls))
        out[label] = {"wall_s_median": wall, "trials_per_s": trials / wall}
        print(f"{label} ({k} process{'es' if k > 1 else ''}): {trials} trials in {wall:.1f} s = "
              f"{trials / wall:.2f} trials/s (median of {reps})", flush=True)
    assert rates["single_world_loop"] == rates["workers"], rates  # seeded trials: the same results
    out["success"] = rates["workers"]
    speedup = out["workers"]["trials_per_s"] / out["single_world_loop"]["trials_per_s"]
    out["speedup_workers_vs_single_world_loop"] = speedup
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20, help="trials per skill pair (4 pairs; the paper's n)")
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--reps", type=int, default=1)
    args = ap.parse_args()
    before = uptime()
    results = {"uptime_before": before}
    results["transition_trials"] = trials_per_second(args.n, args.workers, args.reps)
    results["real_time_factor_1khz"] = rtf = real_time_factor(max(args.reps, 3))
    results["uptime_after"] = uptime()
    t = results["transition_trials"]
    print(f"speed-up {t['speedup_workers_vs_single_world_loop']:.2f}x with {args.workers} workers; runner "
          f"{rtf['runner_real_time_factor']:.1f}x real time at 1 kHz, {rtf['ratio_runner_to_servo_baseline']:.2f}x "
          f"the servo baseline; load: {before}")
    out = REPO / "benchmarks/results/eval_runner_speed.json"
    write_text_atomic(out, json.dumps(results, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
