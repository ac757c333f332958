"""``rpgkit demo``: the main job end to end on data the project ships (datasets/samples/).

Each step is a small function that calls the packages' public API, or runs an ``rpgkit`` command as a
user would, and writes into the output folder; ``summary.json`` records what each step measured. A
failing step stops the demo with its error.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from rich.console import Console

from rpgkit.errors import RpgkitError
from rpgkit.motionlib import RobotMotion, load_motion
from rpgkit.motionlib.io import import_motion
from rpgkit.motionlib.manifest import ManifestEntry, read_manifest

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


def _rpgkit(*args: object) -> None:
    """Run one ``rpgkit`` command as a user would (same interpreter); raise if it fails."""
    cmd = [sys.executable, "-m", "rpgkit", *map(str, args)]
    console.print(f"[dim]$ rpgkit {' '.join(map(str, args))}[/]")
    proc = subprocess.run(cmd, check=False, env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    if proc.returncode != 0:
        raise RpgkitError(f"demo step failed: rpgkit {' '.join(map(str, args))} exited {proc.returncode}")


def step_human_video(cfg: DemoConfig, ctx: dict) -> dict:
    """Film the shipped keyframed human punch: a rendered mannequin video with known ground truth."""
    from rpgkit.samples import human_punch_sample
    from rpgkit.video.synthetic import render_mannequin_video

    clip = human_punch_sample()
    ctx["human_truth"] = clip
    clip.save(cfg.out / "human_punch_truth.npz")
    size = (640, 360) if cfg.quick else (1280, 720)
    render_mannequin_video(clip.joints, clip.fps, cfg.out / "human_punch.mp4", size=size)
    return {"video": str(cfg.out / "human_punch.mp4"), "frames": clip.num_frames, "size": size}


def step_video_to_clip(cfg: DemoConfig, ctx: dict) -> dict:
    """`rpgkit video`: MediaPipe Pose + SMPL fitting on the mannequin video, scored against the truth."""
    from rpgkit.human import load_human_clip
    from rpgkit.video.synthetic import aligned_joint_error

    _rpgkit("video", cfg.out / "human_punch.mp4", "-o", cfg.out / "human_punch_clip.npz",
            "--report", cfg.out / "human_punch_video_report.json")
    fitted = load_human_clip(cfg.out / "human_punch_clip.npz")
    err = np.asarray(aligned_joint_error(fitted.joints, ctx["human_truth"].joints))
    report = json.loads((cfg.out / "human_punch_video_report.json").read_text())
    return {"clip": str(cfg.out / "human_punch_clip.npz"), "detected_frac": report["detected_frac"],
            "reprojection_px_mean": report.get("reprojection_px_mean"),
            "joint_err_vs_truth_mm": float(np.nanmean(err) * 1000)}


def step_retarget(cfg: DemoConfig, ctx: dict) -> dict:
    """`rpgkit retarget`: the video clip to a G1 punch, with the quality report."""
    out = cfg.out / "punch_from_video.npz"
    _rpgkit("retarget", cfg.out / "human_punch_clip.npz", "-o", out, "--skill", "punch",
            "--report", cfg.out / "punch_from_video_report.json")
    report = json.loads((cfg.out / "punch_from_video_report.json").read_text())
    keys = ("pos_err_mean_mm", "foot_slide_frac", "penetration_frac", "float_frac", "joint_limit_violations")
    return {"motion": str(out), **{k: report[k] for k in keys if k in report}}


def step_render(cfg: DemoConfig, ctx: dict) -> dict:
    """Render the reference motion to out/punch.mp4 (MuJoCo offscreen)."""
    if not cfg.video:
        return {"skipped": "--no-video"}
    from rpgkit.motionlib.render import render_motion

    path = render_motion(ctx["motion"], cfg.out / "punch.mp4")
    _rpgkit("motion", "render", cfg.out / "punch_from_video.npz", "-o", cfg.out / "punch_from_video.mp4")
    return {"videos": [str(path), str(cfg.out / "punch_from_video.mp4")]}


def step_train(cfg: DemoConfig, ctx: dict) -> dict:
    """`rpgkit train experts`: one PPO expert per skill (keyframed punch, video punch) with RPG randomization."""
    manifest = cfg.out / "skills.yaml"
    manifest.write_text("motions:\n  - {file: punch.npz, skill: punch}\n"
                        "  - {file: punch_from_video.npz, skill: video_punch}\n")
    ctx["manifest"] = manifest
    iters, envs = (2, 8) if cfg.quick else (40, 64)
    _rpgkit("train", "experts", "--motions", manifest, "--out", cfg.out / "run", "--iterations", iters,
            "--num-envs", envs, "--seed", 0)
    metrics = (cfg.out / "run" / "metrics.csv").read_text().splitlines()
    header, last = metrics[0].split(","), metrics[-1].split(",")
    row = dict(zip(header, last, strict=False))
    return {"run": str(cfg.out / "run"), "iterations": iters, "num_envs": envs,
            **{k: float(row[k]) for k in ("env_steps", "mean_reward", "mean_episode_length") if k in row}}


def step_eval(cfg: DemoConfig, ctx: dict) -> dict:
    """`rpgkit eval`: sim2sim at 1 kHz with its own PD loop, the paper's Tables I-III for the trained experts."""
    experts = cfg.out / "run" / "experts"
    policies = ",".join(str(experts / s / "latest.pt") for s in ("punch", "video_punch"))
    _rpgkit("eval", "--table", "all", "--method", f"rpg={policies}", "--motions", ctx["manifest"],
            "--n", 2 if cfg.quick else 5, "--json", cfg.out / "tables.json", "--md", cfg.out / "tables.md")
    tables = json.loads((cfg.out / "tables.json").read_text())
    return {"tables": str(cfg.out / "tables.md"), "tracking": tables.get("tracking", {}).get("rpg")}


def step_deploy(cfg: DemoConfig, ctx: dict) -> dict:
    """`rpgkit deploy`: stand by default, hold a skill button, switch mid-skill; then ONNX export."""
    script = cfg.out / "combo.yaml"
    script.write_text("duration: 8.0\nevents:\n  - {at: 0.0, stand: true}\n  - {at: 1.0, hold: punch}\n"
                      "  - {at: 2.5, hold: video_punch}\n  - {at: 4.5, release: true}\n")
    args = ["deploy", "sim", "--policy", cfg.out / "run", "--motions", ctx["manifest"], "--script", script,
            "--report", cfg.out / "deploy.json"]
    if cfg.video:
        args += ["--video", cfg.out / "deploy.mp4"]
    _rpgkit(*args)
    _rpgkit("deploy", "export", cfg.out / "run", "--skill", "punch", "-o", cfg.out / "punch_expert.onnx")
    report = json.loads((cfg.out / "deploy.json").read_text())
    return {"report": str(cfg.out / "deploy.json"), "onnx": str(cfg.out / "punch_expert.onnx"),
            **{k: report[k] for k in ("falls", "switch_latency_ms") if k in report}}


REPO = Path(__file__).resolve().parents[1]
# The selected RPG experts: phase 13 at iteration 1100 (slim policies; the resumable run is runs/rpg).
COMMITTED_RUN = REPO / "runs" / "rpg_p13_1100"
COMMITTED_GATE = REPO / "runs" / "rpg_gate"  # a gate over runs/rpg_p13_1100 (one bundle: experts, clips inside)
COMMITTED_MANIFEST = REPO / "datasets" / "manifests" / "rpg_fight_clean.yaml"
# ASAP's locomotion policy, the paper's and issue 16's stance for the skill combo. rpgkit's own `stand`
# catches the experts' moving states badly (a sword released mid-slash falls in it; docs/training.md).
DEC_LOCO = Path("asap") / "policies" / "dec_loco_g1_29dof.onnx"


def _stance_policy() -> str:
    """ASAP's dec_loco when the team's data folder has it, else rpgkit's own stand policy."""
    from rpgkit.run_paths import DATA_VAR

    data = Path(os.environ.get(DATA_VAR) or REPO.parent / "shared" / "data")
    return str(data / DEC_LOCO) if (data / DEC_LOCO).is_file() else "stand"


def _available_clips(quick: bool) -> list[ManifestEntry]:
    """The committed run's manifest entries whose files are on this machine. The sword clip ships with the
    project; jump, punch and kick live in the team's data folder (ASAP, PBHC). ``quick`` keeps the first
    available one."""
    found = read_manifest(COMMITTED_MANIFEST, skip_missing=True)
    if quick:  # a clip that ships with the project first (the sword), then any
        found = sorted(found, key=lambda e: not e.file.is_relative_to(REPO))[:1]
    return found


def step_trained_experts(cfg: DemoConfig, ctx: dict) -> dict:
    """`rpgkit eval` of the committed experts (runs/rpg_p13_1100, trained for hours): which skills they complete."""
    import yaml

    if not (COMMITTED_RUN / "experts").is_dir():
        return {"skipped": f"{COMMITTED_RUN} is not here (it ships with a source checkout, not the wheel)"}
    clips = _available_clips(cfg.quick)
    if not clips:
        return {"skipped": f"none of the clips of {COMMITTED_MANIFEST} is on this machine"}
    manifest = cfg.out / "trained_skills.yaml"
    entries = [{"file": str(c.file), "skill": c.skill, "feet": c.feet} for c in clips]
    manifest.write_text(yaml.safe_dump({"motions": entries}, sort_keys=False))
    ctx["trained_manifest"] = manifest
    ctx["durations"] = {c.skill: import_motion(c.file).duration for c in clips}  # cleaning keeps the frames
    policies = ",".join(str(COMMITTED_RUN / "experts" / c.skill / "policy.pt") for c in clips)
    args = ["eval", "--table", "tracking", "--method", f"rpg={policies}", "--motions", manifest,
            "--json", cfg.out / "trained_tables.json", "--md", cfg.out / "trained_tables.md"]
    if cfg.video:
        args += ["--video", cfg.out / "trained_experts.mp4"]
    _rpgkit(*args)
    skills = _tracked_skills(cfg.out / "trained_tables.json", "rpg")
    ctx["done_skills"] = [k for k, v in skills.items() if v["done"]]
    return {"run": str(COMMITTED_RUN), "skills": skills,
            "note": "done = tracked to the clip's end under the evaluator's success rule; the 'train' step's "
                    "run is a short demonstration of the trainer, not these experts"}


def _tracked_skills(tables_json: Path, method: str) -> dict:
    """Per skill of an `rpgkit eval --table tracking` JSON: done (the success rule held to the clip's end)."""
    tracking = json.loads(tables_json.read_text())["tracking"][method]
    return {k: {"done": bool(v["success"] >= 1.0), "fell": not v["survived"], "E_gmpbpe_mm": v["E_gmpbpe"],
                "ends_at_s": v["fail_time"]} for k, v in tracking.items()}


def _deploy_sim(cfg: DemoConfig, policy: Path, skills: list[str], script: Path, name: str, *extra) -> dict:
    """`rpgkit deploy sim` of ``skills`` of ``policy`` over the stance policy; its report's falls and latencies."""
    stance = _stance_policy()
    report = cfg.out / f"{name}.json"
    args = ["deploy", "sim", "--policy", policy, "--skills", ",".join(skills), "--locomotion", stance, *extra,
            "--script", script, "--report", report]
    if cfg.video:
        args += ["--video", cfg.out / f"{name}.mp4"]
    _rpgkit(*args)
    rep = json.loads(report.read_text())
    return {"skills": skills, "locomotion": Path(stance).name, "report": str(report),
            **{k: rep[k] for k in ("falls", "switch_latency_ms") if k in rep}}


def step_trained_deploy(cfg: DemoConfig, ctx: dict) -> dict:
    """`rpgkit deploy sim` of the committed experts: stand, then each skill they complete, button held."""
    done = ctx.get("done_skills", [])
    if not done:
        return {"skipped": "no committed expert completes its clip yet (see trained_experts)"}
    durations = ctx["durations"]
    t, events = 1.0, ["  - {at: 0.0, stand: true}"]
    for skill in done:
        duration = durations[skill]
        events += [f"  - {{at: {t:.2f}, hold: {skill}}}", f"  - {{at: {t + duration:.2f}, release: true}}"]
        t += duration + 1.5
    script = cfg.out / "trained_combo.yaml"
    script.write_text(f"duration: {t:.2f}\nevents:\n" + "\n".join(events) + "\n")
    ctx["trained_script"] = script
    return _deploy_sim(cfg, COMMITTED_RUN, done, script, "trained_deploy", "--motions", ctx["trained_manifest"])


def step_trained_gate(cfg: DemoConfig, ctx: dict) -> dict:
    """The committed gate (over runs/rpg_p13_1100's experts, carried in its bundle): `rpgkit eval` and the same
    deploy, on the skills the trained_experts step found done."""
    done = ctx.get("done_skills", [])
    if not done:
        return {"skipped": "no committed expert completes its clip yet (see trained_experts)"}
    if not (COMMITTED_GATE / "gating").is_dir():
        return {"skipped": f"{COMMITTED_GATE} is not here (it ships with a source checkout, not the wheel)"}
    _rpgkit("eval", "--table", "tracking", "--method", f"gate={COMMITTED_GATE}", "--motions", ctx["trained_manifest"],
            "--json", cfg.out / "gate_tables.json", "--md", cfg.out / "gate_tables.md")
    deploy = _deploy_sim(cfg, COMMITTED_GATE, done, ctx["trained_script"], "gate_deploy")
    return {"run": str(COMMITTED_GATE), **deploy, "skills": _tracked_skills(cfg.out / "gate_tables.json", "gate"),
            "note": "the gate blends the experts its bundle carries, runs/rpg_p13_1100's (upper/lower body weights); "
                    "trained_deploy switches the committed experts (runs/rpg_p13_1100) hard"}


STEPS: tuple[tuple[str, Callable[[DemoConfig, dict], dict]], ...] = (
    ("sample", step_sample),
    ("pd_playback", step_pd_playback),
    ("human_video", step_human_video),
    ("video_to_clip", step_video_to_clip),
    ("retarget", step_retarget),
    ("render", step_render),
    ("train", step_train),
    ("eval", step_eval),
    ("deploy", step_deploy),
    ("trained_experts", step_trained_experts),
    ("trained_deploy", step_trained_deploy),
    ("trained_gate", step_trained_gate),
)


def run_demo(cfg: DemoConfig) -> dict:
    cfg.out.mkdir(parents=True, exist_ok=True)
    ctx: dict = {}
    summary: dict = {}
    for name, fn in STEPS:
        t0 = time.perf_counter()
        console.rule(f"[bold]demo: {name}[/] — {fn.__doc__.splitlines()[0]}")
        result = fn(cfg, ctx)
        result["seconds"] = round(time.perf_counter() - t0, 2)
        summary[name] = result
        console.print(result)
    (cfg.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    console.print(f"[green]demo written to {cfg.out}[/]")
    return summary
