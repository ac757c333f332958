"""Speed of the sim2sim runner: real-time factor of a rollout at 1 kHz with the explicit PD loop.

Baseline, measured in the same run: the same number of physics steps with MuJoCo's built-in position
servos (no Python in the inner loop, ``mj_step`` with ``nstep``). The ratio is the cost of rpgkit's own
PD torque loop, recording and policy calls. Medians over repetitions.

    .venv/bin/python benchmarks/eval_runner_speed.py [--reps 5]
writes benchmarks/results/eval_runner_speed.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import mujoco
import numpy as np

from rpgkit.atomic import write_text_atomic
from rpgkit.eval.sim2sim import Schedule, Sim2SimConfig, Sim2SimRunner
from rpgkit.motionlib import RobotMotion
from rpgkit.policy.interface import ReferenceHoldPolicy
from rpgkit.robot import load_robot
from rpgkit.tracking.reference import ReferenceClip

REPO = Path(__file__).resolve().parents[1]


def standing_clip(seconds: float) -> ReferenceClip:
    robot = load_robot("g1_23dof")
    T = int(seconds * 50) + 1
    m = RobotMotion(50.0, "g1_23dof", robot.joint_names, np.tile(robot.default_joint_pos, (T, 1)),
                    np.tile([0.0, 0.0, 0.8], (T, 1)), np.tile([1.0, 0, 0, 0], (T, 1)))
    return ReferenceClip(m, robot)


def baseline_seconds(sim_dt: float, seconds: float) -> float:
    robot = load_robot("g1_23dof", gains="hold", actuator="position", sim_dt=sim_dt)
    m = robot.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = m.key_qpos[0]
    d.ctrl[robot.mj_indices().actuator] = robot.default_joint_pos
    steps_per_control = round(0.02 / sim_dt)
    t0 = time.perf_counter()
    for _ in range(int(seconds / 0.02)):
        mujoco.mj_step(m, d, nstep=steps_per_control)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args()
    results = {}
    clip = standing_clip(args.seconds)
    for sim_dt in (0.001, 0.005):
        runner = Sim2SimRunner([clip], Sim2SimConfig(sim_dt=sim_dt))
        policy = ReferenceHoldPolicy()
        ours, base = [], []
        for _ in range(args.reps):
            t0 = time.perf_counter()
            r = runner.run(policy, Schedule((0,)))
            ours.append(time.perf_counter() - t0)
            base.append(baseline_seconds(sim_dt, args.seconds))
        assert not r.fell
        sim_seconds = r.time[-1]
        med, med_b = float(np.median(ours)), float(np.median(base))
        results[f"sim_dt_{sim_dt}"] = {
            "sim_seconds": float(sim_seconds), "runner_wall_s_median": med, "baseline_wall_s_median": med_b,
            "runner_real_time_factor": float(sim_seconds / med), "ratio_runner_to_baseline": med / med_b,
        }
        print(f"sim dt {sim_dt * 1e3:g} ms: runner {med:.2f} s for {sim_seconds:.1f} s simulated "
              f"({sim_seconds / med:.1f}x real time), baseline (MuJoCo servos, nstep) {med_b:.2f} s, "
              f"ratio {med / med_b:.2f} (medians of {args.reps})")
    out = REPO / "benchmarks/results/eval_runner_speed.json"
    write_text_atomic(out, json.dumps(results, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
