"""Retargeting speed, single process: rpgkit's IK vs a mink per-frame IK run the way GMR runs it.

Inputs: the Bandai kick BVH and the ASAP kick SMPL clip (``$RPGKIT_DATA``). Both methods get the same
scaled, stance-pinned targets (``rpgkit.retarget.pipeline.prepare_targets``), so only the solver
differs. The baseline is GMR's recipe on mink 1.3.0: one ``FrameTask`` per keypoint (plus pelvis and
torso orientation), a ``PostureTask``, ``ConfigurationLimit`` + ``VelocityLimit``, DAQP, LM damping 0.5,
``solve_ik`` + ``integrate_inplace`` repeated per frame while the task error drops by more than 0.001
(at most 10 times), warm-started from the previous frame. The figure is frames/s, wall clock and (in
brackets) per CPU-second of this process (robust to other jobs on a shared machine), median of
``--repeats`` runs; rpgkit's covers target building (smoothing, scaling, contacts) + IK, the
baseline's only its IK; the last column adds rpgkit's FK of the 27 bodies and the quality report.
Ratios use CPU time and the baseline of the same run.

Usage::

    .venv/bin/python benchmarks/retarget_speed.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import mink
import numpy as np
from rich.console import Console
from rich.table import Table

from rpgkit.human import read_human_motion
from rpgkit.retarget import RetargetConfig, retarget_clip
from rpgkit.retarget.correspondence import GROUP, KEYPOINT_NAMES, KEYPOINTS, G1Proportions
from rpgkit.retarget.pipeline import prepare_targets
from rpgkit.robot import load_robot

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
INPUTS = {"bandai kick (BVH)": DATA / "bandai/dataset-1_kick_normal_001.bvh",
          "asap kick (SMPL)": DATA / "asap/smpl/video_kick_level1_filter_amass.npz"}


class MinkBaseline:
    """GMR-style per-frame mink IK on the same G1 model and targets."""

    def __init__(self, cfg: RetargetConfig) -> None:
        robot = load_robot(cfg.robot)
        spec = robot.spec()
        for name in KEYPOINT_NAMES:
            body, off = KEYPOINTS[name]
            spec.body(body).add_site(name=f"kp_{name}", pos=list(off))
        self.model = spec.compile()
        self.cfg = cfg
        self.conf = mink.Configuration(self.model)
        self.kp_tasks = [mink.FrameTask(f"kp_{n}", "site", position_cost=getattr(cfg, f"w_{GROUP[n]}"),
                                        orientation_cost=0.0, lm_damping=1.0) for n in KEYPOINT_NAMES]
        self.rot_tasks = [mink.FrameTask(b, "body", position_cost=0.0, orientation_cost=w, lm_damping=1.0)
                          for b, w in (("pelvis", cfg.w_pelvis_rot), ("torso_link", cfg.w_torso_rot))]
        self.posture = mink.PostureTask(self.model, cost=cfg.w_posture)
        q0 = self.model.key_qpos[0].copy()
        self.posture.set_target(q0)
        vel = {n: float(v) for n, v in zip(robot.joint_names, robot.velocity_limit, strict=True)}
        self.limits = [mink.ConfigurationLimit(self.model), mink.VelocityLimit(self.model, vel)]
        self.tasks = [*self.kp_tasks, *self.rot_tasks, self.posture]
        self.q0 = q0

    def run(self, tg, fps: float) -> np.ndarray:
        self.conf.update(self.q0.copy())
        dt = 1.0 / fps
        out = np.empty((tg.pos.shape[0], self.model.nq))
        for t in range(tg.pos.shape[0]):
            for k, task in enumerate(self.kp_tasks):
                task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.identity(), tg.pos[t, k]))
            for task, R in zip(self.rot_tasks, (tg.pelvis_rot[t], tg.torso_rot[t]), strict=True):
                task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), np.zeros(3)))
            err = np.inf
            for _ in range(10 if t else 50):
                vel = mink.solve_ik(self.conf, self.tasks, dt, "daqp", damping=0.5, limits=self.limits)
                self.conf.integrate_inplace(vel, dt)
                new = sum(np.linalg.norm(task.compute_error(self.conf)) for task in self.kp_tasks)
                if err - new < 1e-3:
                    break
                err = new
            out[t] = self.conf.q
        return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cfg = RetargetConfig()
    g1p = G1Proportions.of(load_robot(cfg.robot).mj_model)
    base = MinkBaseline(cfg)
    load = os.getloadavg()[0]
    rows = {}
    for label, path in INPUTS.items():
        clip = read_human_motion(path)
        for c in (cfg, cfg.override(iters=2)):  # warm: models compiled, caches filled
            retarget_clip(clip.slice(0, 10), c)
        T = clip.num_frames
        tg, _ = prepare_targets(clip, cfg, g1p)
        runs = {"rpgkit": lambda c=clip: retarget_clip(c, cfg),
                "rpgkit_iters2": lambda c=clip: retarget_clip(c, cfg.override(iters=2)),
                "mink_gmr_recipe": lambda c=clip, tg=tg: base.run(tg, c.fps)}  # IK only
        wall = {k: [] for k in runs}
        cpu = {k: [] for k in runs}
        end_to_end = []
        for _ in range(args.repeats):
            for k, fn in runs.items():
                t0, c0 = time.perf_counter(), time.process_time()
                res = fn()
                c1 = time.process_time()
                if k.startswith("rpgkit"):  # targets + IK, as timed inside retarget_clip
                    wall[k].append(T / res.seconds)
                    cpu[k].append(T / res.cpu_seconds)
                    if k == "rpgkit":  # ... and everything: + FK of the 27 bodies + quality report
                        end_to_end.append(T / (c1 - c0))
                else:
                    wall[k].append(T / (time.perf_counter() - t0))
                    cpu[k].append(T / (c1 - c0))
        rows[label] = {"frames": T, **{f"{k}_fps": statistics.median(v) for k, v in wall.items()},
                       **{f"{k}_cpu_fps": statistics.median(v) for k, v in cpu.items()},
                       "rpgkit_end_to_end_cpu_fps": statistics.median(end_to_end)}
    table = Table(title=f"retarget speed, single process, median of {args.repeats} (load average {load:.1f}, "
                        f"{os.cpu_count()} CPUs)")
    for col in ("input", "frames", "rpgkit fps (cpu)", "rpgkit iters=2 fps (cpu)", "mink GMR recipe fps (cpu)",
                "ratio rpgkit/mink (cpu)", "rpgkit end-to-end cpu fps"):
        table.add_column(col, justify="left" if col == "input" else "right")
    for label, r in rows.items():
        r["ratio_vs_mink"] = r["rpgkit_cpu_fps"] / r["mink_gmr_recipe_cpu_fps"]
        cell = lambda k, r=r: f"{r[k + '_fps']:.0f} ({r[k + '_cpu_fps']:.0f})"  # noqa: E731
        table.add_row(label, str(r["frames"]), cell("rpgkit"), cell("rpgkit_iters2"), cell("mink_gmr_recipe"),
                      f"{r['ratio_vs_mink']:.1f}x", f"{r['rpgkit_end_to_end_cpu_fps']:.0f}")
    Console(width=160).print(table)
    out = REPO / "benchmarks/results/retarget_speed.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"load_average_1min": load, "cpus": os.cpu_count(), "repeats": args.repeats,
                               "inputs": rows}, indent=2) + "\n")
    print(f"wrote {out.relative_to(REPO)}")


if __name__ == "__main__":
    main()
