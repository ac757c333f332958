"""Per-control-step compute of the deploy pipeline's policies against the 20 ms (50 Hz) budget.

Measures, on this machine and in one run, the median time of one ``act()`` (observation building +
network) for: one rpgkit expert (the baseline), a gated policy over 4 experts (torch), the same gated
network exported to ONNX (onnxruntime, network only), and ASAP's dec_loco locomotion policy when
``$RPGKIT_DATA`` has it. Prints each median in ms, its ratio to the single expert, and the share of
the 20 ms control period. Networks have the paper's size (512-256-128 experts, 256-128 gate) with
random weights: timing does not depend on training.

    python benchmarks/deploy_step_latency.py [--repeats 300]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))


def median_ms(fn, repeats: int) -> float:
    for _ in range(10):
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1000 * float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=300)
    args = ap.parse_args()
    torch.set_num_threads(1)
    from test_gating_policy import expert_checkpoint

    from rpgkit.motionlib import load_motion
    from rpgkit.policy.checkpoint import ExpertPolicy
    from rpgkit.policy.gating import GatedPolicy
    from rpgkit.policy.interface import PolicyInput
    from rpgkit.policy.onnx import OnnxPolicy, PolicyMetadata, export_onnx
    from rpgkit.policy.tracking_policy import TrackingPolicy, exportable
    from rpgkit.robot import load_robot

    robot = load_robot("g1_23dof")
    skills = ("jump", "punch", "sword", "kick")
    ckpts = [expert_checkpoint(s, i, robot, hidden=(512, 256, 128)) for i, s in enumerate(skills)]
    punch = load_motion(REPO / "datasets/samples/punch_keyframed.npz")
    motions = [replace(punch, skill=s) for s in skills]
    kw = dict(robot_variant="g1_23dof", kp=robot.kp, kd=robot.kd, default_joint_pos=robot.default_joint_pos,
              action_scale=0.25)
    expert = TrackingPolicy(ExpertPolicy(ckpts[1]), motions[1:2], ("punch",), gated=False, name="punch", **kw)
    gated_net = GatedPolicy([ExpertPolicy(c) for c in ckpts])
    gated = TrackingPolicy(gated_net, motions, skills, gated=True, name="gate", **kw)
    inp = PolicyInput(time=0.5, skill=1, joint_pos=robot.default_joint_pos, joint_vel=np.zeros(23),
                      root_pos=np.array([0, 0, 0.78]), root_quat=np.array([1.0, 0, 0, 0]), root_lin_vel_b=np.zeros(3),
                      root_ang_vel_b=np.zeros(3), projected_gravity=np.array([0, 0, -1.0]), last_action=np.zeros(23))
    rows = {"expert (torch, obs + net)": median_ms(lambda: expert.act(inp), args.repeats),
            "gated 4 experts (torch, obs + net)": median_ms(lambda: gated.act(inp), args.repeats)}
    net, outs = exportable(gated_net)
    layout = [tuple(x) for x in gated_net.obs_layout["policy"]] + [("task_onehot", 4)]
    with tempfile.TemporaryDirectory() as d:
        path = export_onnx(net, PolicyMetadata.for_robot(robot, kind="gated", obs_terms=layout, skills=skills),
                           Path(d) / "g.onnx", output_names=outs)
        onnx_pol = OnnxPolicy(path)
        x = np.zeros((1, 719), np.float32)
        rows["gated 4 experts (ONNX, net only)"] = median_ms(lambda: onnx_pol.run(x), args.repeats)
    data = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
    dec = data / "asap/policies/dec_loco_g1_29dof.onnx"
    if dec.is_file():
        from rpgkit.policy.locomotion import AsapDecLocoPolicy

        loco = AsapDecLocoPolicy(dec, robot)
        loco.set_command((0.3, 0.0), 0.0)
        rows["ASAP dec_loco (ONNX, obs + net)"] = median_ms(lambda: loco.act(inp), args.repeats)
    base = rows["expert (torch, obs + net)"]
    print(f"{'policy step':40s} {'median ms':>10s} {'x expert':>9s} {'% of 20 ms':>11s}")
    for k, v in rows.items():
        print(f"{k:40s} {v:10.3f} {v / base:9.2f} {100 * v / 20.0:10.1f}%")


if __name__ == "__main__":
    main()
