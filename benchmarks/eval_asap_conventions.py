"""Which conventions make ASAP's released experts work in rpgkit's sim2sim, one choice flipped at a time.

For each ASAP expert / clip pair (kick_level1, jump_forward_level1) this runs the expert with the
HumanoidVerse conventions (the baseline of this script) and with one choice changed: history order,
term order, phase lead, initial state, sim rate, gains, default pose, and the perturbations
(observation noise, control delay, low friction). It prints fell / success / E_gmpbpe / E_mpjpe /
E_rootre per variant and the ratio of E_mpjpe to the baseline measured in the same run.

It also runs the expert *open loop* on the reference itself (observations built from the clip, the
robot not simulated) and compares the per-joint offset "PD target - reference" it commands there with
the closed-loop offset "robot - reference" in the sim: if they agree, the tracking error is the policy's
own preferred posture on this clip, not an artefact of our robot model or PD loop.

    RPGKIT_DATA=../shared/data .venv/bin/python benchmarks/eval_asap_conventions.py
writes benchmarks/results/eval_asap_conventions.{json,md}.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import track
from rich.table import Table

from rpgkit.atomic import write_text_atomic
from rpgkit.eval.metrics import tracking_metrics
from rpgkit.eval.sim2sim import Sim2SimConfig, Sim2SimRunner
from rpgkit.motionlib.ground import grounded
from rpgkit.policy.asap import AsapObsConventions, AsapTrackingPolicy
from rpgkit.policy.interface import ControlSpec, PolicyInput
from rpgkit.robot import load_robot
from rpgkit.robot import quat_rotate_inverse_wxyz as _quat_rotate_inverse
from rpgkit.tracking.reference import ReferenceClip, load_reference

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
PAIRS = {
    "kick": ("mimic_kick_level1.onnx", "0-motions_raw_tairantestbed_smpl_video_kick_level1_filter_amass.pkl"),
    "jump_forward": ("mimic_jump_forward_level1.onnx",
                     "0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl"),
}
# name -> (Sim2SimConfig overrides, AsapObsConventions overrides, (gains, default_pose))
VARIANTS: dict[str, tuple[dict, dict, tuple[str, str]]] = {
    "humanoidverse (baseline)": ({}, {}, ("asap", "asap")),
    "history oldest first": ({}, {"history_newest_first": False}, ("asap", "asap")),
    "config term order": ({}, {"sorted_terms": False}, ("asap", "asap")),
    "phase without lead": ({}, {"phase_lead_steps": 0}, ("asap", "asap")),
    "phase lead 2 steps": ({}, {"phase_lead_steps": 2}, ("asap", "asap")),
    "history includes current step": ({}, {"history_includes_current": True}, ("asap", "asap")),
    "ang vel in world frame": ({}, {"ang_vel_in_world": True}, ("asap", "asap")),
    "torso IMU as base": ({"imu_body": "torso_link"}, {}, ("asap", "asap")),
    "init default pose": ({"init": "default"}, {}, ("asap", "asap")),
    "sim dt 5 ms": ({"sim_dt": 0.005}, {}, ("asap", "asap")),
    "pbhc gains": ({}, {}, ("pbhc", "asap")),
    "pbhc default pose": ({}, {}, ("asap", "pbhc")),
    "obs noise x1": ({"obs_noise": 1.0, "seed": 0}, {}, ("asap", "asap")),
    "control delay 20 ms": ({"control_delay": 0.02}, {}, ("asap", "asap")),
    "friction 0.4": ({"friction": 0.4}, {}, ("asap", "asap")),
    # What-if on the robot model (not a convention): ASAP trained on the pre-rev-1.0 G1 URDF whose
    # torso_link weighs 8.562 kg (example-robot-data's rev 1.0: 6.78 kg): add the 1.782 kg difference.
    "torso +1.78 kg (ASAP URDF)": ({}, {}, ("asap", "asap")),
}
MODEL_EDITS = {"torso +1.78 kg (ASAP URDF)": {"torso_link": 8.562 - 6.78}}  # kg added


def make_policy(onnx: Path, conv: dict, gains: str, pose: str) -> AsapTrackingPolicy:
    policy = AsapTrackingPolicy(onnx, replace(AsapObsConventions(), **conv))
    if (gains, pose) != ("asap", "asap"):
        robot = load_robot("g1_23dof", gains=gains, default_pose=pose)
        policy.control = ControlSpec.of_robot(robot)
        policy.obs.default_joint_pos = robot.default_joint_pos
    return policy


def open_loop_offsets(policy: AsapTrackingPolicy, clip: ReferenceClip) -> np.ndarray:
    """Mean (PD target - reference joint angle) when the policy observes the reference itself."""
    policy.reset()
    last = np.zeros(23)
    diffs = []
    g = np.array([0.0, 0.0, -1.0])
    for step in range(int(clip.duration / 0.02) + 1):
        r = clip.state(step * 0.02)
        inp = PolicyInput(
            time=r.time, skill=0, joint_pos=r.joint_pos, joint_vel=r.joint_vel, root_pos=r.root_pos,
            root_quat=r.root_quat, root_lin_vel_b=_quat_rotate_inverse(r.root_quat, r.root_lin_vel_w),
            root_ang_vel_b=_quat_rotate_inverse(r.root_quat, r.root_ang_vel_w),
            projected_gravity=_quat_rotate_inverse(r.root_quat, g), last_action=last, reference=r,
        )
        out = policy.act(inp)
        last = out.action
        diffs.append(out.joint_target - r.joint_pos)
    return np.mean(diffs, axis=0)


def nose_down_deg(quat_wxyz: np.ndarray) -> float:
    """Mean elevation of a body's x axis (forward) above the horizontal [deg]; negative = pitched down."""
    from scipy.spatial.transform import Rotation

    x = Rotation.from_quat(quat_wxyz[:, [1, 2, 3, 0]]).apply([1.0, 0.0, 0.0])
    return float(np.degrees(np.arcsin(np.clip(x[:, 2], -1, 1))).mean())


def pelvis_and_torso_pitch(r) -> dict:
    """Forward pitch of pelvis and torso, robot vs reference, over a rollout [deg]."""
    from rpgkit.robot.kinematics import forward_kinematics

    robot = load_robot("g1_23dof")
    it = robot.tracked_point_names.index("torso_link")
    _, q_ref = forward_kinematics(robot, r.ref_root_pos, r.ref_root_quat, r.ref_joint_pos)
    _, q_rob = forward_kinematics(robot, r.root_pos, r.root_quat, r.joint_pos)
    return {"pelvis_ref": nose_down_deg(r.ref_root_quat), "pelvis_robot": nose_down_deg(r.root_quat),
            "torso_ref": nose_down_deg(q_ref[:, it]), "torso_robot": nose_down_deg(q_rob[:, it]),
            "pelvis_height_ref": float(r.ref_root_pos[:, 2].mean()),
            "pelvis_height_robot": float(r.root_pos[:, 2].mean())}


def main() -> int:
    console = Console(width=130)
    if not (DATA / "asap/policies").is_dir():
        console.print(f"ASAP data not found under {DATA} (set RPGKIT_DATA)")
        return 1
    results: dict = {}
    names = load_robot("g1_23dof").joint_names
    for skill, (onnx, clip_file) in PAIRS.items():
        # Grounded like `rpgkit eval` and `rpgkit train` do (the kick clip floats 4.3 cm, the jump 6.8 cm).
        clip = ReferenceClip(grounded(load_reference(DATA / "asap/g1" / clip_file)))
        results[skill] = {}
        for variant in track(list(VARIANTS), description=f"{skill}", console=console):
            cfg_over, conv, (gains, pose) = VARIANTS[variant]
            runner = Sim2SimRunner([clip], replace(Sim2SimConfig(), **cfg_over))
            for body, extra in MODEL_EDITS.get(variant, {}).items():
                import mujoco

                bid = mujoco.mj_name2id(runner.model, mujoco.mjtObj.mjOBJ_BODY, body)
                scale = (runner.model.body_mass[bid] + extra) / runner.model.body_mass[bid]
                runner.model.body_inertia[bid] *= scale
                runner.model.body_mass[bid] *= scale
            r = runner.run(make_policy(DATA / "asap/policies" / onnx, conv, gains, pose), stop_on_fall=True)
            m = tracking_metrics(r)
            results[skill][variant] = {"fell": r.fell, "fall_time": r.fall_time, **m}
        base = results[skill]["humanoidverse (baseline)"]
        for v in results[skill].values():
            v["E_mpjpe_ratio"] = v["E_mpjpe"] / base["E_mpjpe"]
        # Open loop vs closed loop offsets (baseline conventions).
        policy = make_policy(DATA / "asap/policies" / onnx, {}, "asap", "asap")
        ol = open_loop_offsets(policy, clip)
        r = Sim2SimRunner([clip]).run(policy)
        cl = (r.joint_pos - r.ref_joint_pos).mean(axis=0)
        results[skill]["open_vs_closed_loop"] = {
            "joint_names": list(names), "open_loop_target_minus_ref": ol.round(3).tolist(),
            "closed_loop_robot_minus_ref": cl.round(3).tolist(),
            "correlation": float(np.corrcoef(ol, cl)[0, 1]),
            "closed_loop_offset_explained": float(1 - np.linalg.norm(cl - ol) / np.linalg.norm(cl)),
        }
        results[skill]["posture"] = pelvis_and_torso_pitch(r)

    lines = ["# ASAP experts in rpgkit sim2sim: one convention flipped at a time", "",
             f"sim dt 1 ms unless stated; PD loop in rpgkit; data {DATA}.", ""]
    for skill, res in results.items():
        t = Table(title=f"{skill}: ASAP expert on its own clip")
        cols = ("variant", "fell", "fall at [s]", "success", "E_gmpbpe [mm]", "E_mpjpe [rad]", "ratio",
                "E_rootre [deg]", "E_rootpe [m]")
        for c in cols:
            t.add_column(c, justify="left" if c == "variant" else "right")
        lines += [f"## {skill}", "", "| " + " | ".join(cols).replace("ratio", "E_mpjpe ratio to baseline") + " |",
                  "|---|---|" + "---:|" * (len(cols) - 2)]
        for variant in VARIANTS:
            v = res[variant]
            fall = f"{v['fall_time']:.2f}" if v["fall_time"] is not None else "-"
            row = [variant, "yes" if v["fell"] else "no", fall, f"{v['success']:.0f}", f"{v['E_gmpbpe']:.0f}",
                   f"{v['E_mpjpe']:.3f}", f"{v['E_mpjpe_ratio']:.2f}", f"{v['E_rootre']:.1f}", f"{v['E_rootpe']:.3f}"]
            t.add_row(*row)
            lines.append("| " + " | ".join(row) + " |")
        console.print(t)
        o = res["open_vs_closed_loop"]
        msg = (f"{skill}: per-joint offset commanded open loop on the reference vs realised closed loop: "
               f"correlation {o['correlation']:.2f}, share of the closed-loop offset explained "
               f"{o['closed_loop_offset_explained']:.2f}")
        console.print(msg)
        pz = res["posture"]
        msg2 = (f"{skill}: forward pitch (x-axis elevation, deg) pelvis robot {pz['pelvis_robot']:.1f} vs reference "
                f"{pz['pelvis_ref']:.1f}; torso robot {pz['torso_robot']:.1f} vs reference {pz['torso_ref']:.1f}; "
                f"pelvis height robot {pz['pelvis_height_robot']:.3f} m vs reference {pz['pelvis_height_ref']:.3f} m")
        console.print(msg2)
        lines += ["", msg, "", msg2, ""]
    out = REPO / "benchmarks/results"
    write_text_atomic(out / "eval_asap_conventions.json", json.dumps(results, indent=2) + "\n")
    write_text_atomic(out / "eval_asap_conventions.md", "\n".join(lines) + "\n")
    console.print(f"wrote {out / 'eval_asap_conventions.json'} and .md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
