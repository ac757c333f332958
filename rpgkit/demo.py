"""``rpgkit demo``: the main job end to end on data the project ships (datasets/samples/).

Each step is a small function that calls the packages' public API and writes into the output folder;
the summary (``summary.json``) records what each step measured. Steps that need a feature which is
not installed are reported as skipped with the reason, never silently.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from rich.console import Console

from rpgkit.motionlib import RobotMotion, load_motion

SAMPLES = Path(__file__).resolve().parents[1] / "datasets" / "samples"
console = Console()


@dataclass(frozen=True)
class DemoConfig:
    """Demo settings. ``quick`` shrinks the training budget for tests (seconds instead of minutes)."""

    out: Path
    quick: bool = False
    video: bool = True


def sample_motion() -> RobotMotion:
    path = SAMPLES / "punch_keyframed.npz"
    if path.is_file():
        return load_motion(path)
    from rpgkit.samples import punch_sample

    return punch_sample()


def step_sample(cfg: DemoConfig, ctx: dict) -> dict:
    """Load the shipped keyframed punch and write it in the rpgkit schema."""
    motion = sample_motion()
    ctx["motion"] = motion
    path = motion.save(cfg.out / "punch.npz")
    ctx["motion_path"] = path
    n = motion.body_names
    hand = motion.body_pos_w[:, n.index("right_hand_link")]
    return {"file": str(path), "frames": motion.num_frames, "fps": motion.fps, "duration_s": motion.duration,
            "right_hand_reach_m": float(hand[:, 0].max() - hand[0, 0])}


def step_pd_playback(cfg: DemoConfig, ctx: dict) -> dict:
    """Play the punch on the simulated G1 with stiff PD (no policy): it must stay up and track the arms."""
    from rpgkit.robot import load_robot

    motion: RobotMotion = ctx["motion"]
    robot = load_robot("g1_23dof", gains="hold")
    m = robot.mj_model
    d = mujoco.MjData(m)
    idx = robot.mj_indices()
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[:3] = motion.root_pos[0]
    d.qpos[idx.qpos] = motion.joint_pos[0]
    substeps = round(1.0 / (motion.fps * m.opt.timestep))
    err, heights = [], []
    for t in range(motion.num_frames):
        d.ctrl[idx.actuator] = motion.joint_pos[t]
        mujoco.mj_step(m, d, nstep=substeps)
        err.append(np.abs(d.qpos[idx.qpos] - motion.joint_pos[t]).mean())
        heights.append(d.qpos[2])
    return {"mean_abs_joint_err_rad": float(np.mean(err)), "min_pelvis_height_m": float(np.min(heights)),
            "fell": bool(np.min(heights) < 0.5), "mujoco_warnings": int(sum(w.number for w in d.warning))}


def step_render(cfg: DemoConfig, ctx: dict) -> dict:
    """Render the reference motion to out/punch.mp4 (MuJoCo offscreen)."""
    if not cfg.video:
        return {"skipped": "--no-video"}
    from rpgkit.motionlib.render import render_motion

    path = render_motion(ctx["motion"], cfg.out / "punch.mp4")
    return {"video": str(path)}


STEPS: tuple[tuple[str, Callable[[DemoConfig, dict], dict]], ...] = (
    ("sample", step_sample),
    ("pd_playback", step_pd_playback),
    ("render", step_render),
)


def run_demo(cfg: DemoConfig) -> dict:
    cfg.out.mkdir(parents=True, exist_ok=True)
    ctx: dict = {}
    summary: dict = {}
    for name, fn in STEPS:
        t0 = time.perf_counter()
        console.rule(f"[bold]demo: {name}[/] — {fn.__doc__.splitlines()[0]}")
        try:
            result = fn(cfg, ctx)
        except ImportError as exc:  # a feature that is not built/installed yet
            result = {"skipped": f"not available: {exc}"}
        result["seconds"] = round(time.perf_counter() - t0, 2)
        summary[name] = result
        console.print(result)
    (cfg.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    console.print(f"[green]demo written to {cfg.out}[/]")
    return summary
