"""``rpgkit deploy sim | export | robot``: the game-like control pipeline, ONNX export, robot bridge."""

from __future__ import annotations

import os
from pathlib import Path

import typer

from rpgkit.commands._checks import check_deploy_sim_args, check_export_args
from rpgkit.commands._common import skill_list, user_errors

if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen video (read when mujoco is imported)


def _pipeline(policy, motions, locomotion, script, keyboard, gamepad, only=None):
    """Skills, the control pipeline over the locomotion slot, and the command source (sim and robot alike)."""
    from rpgkit.deploy.pipeline import ControlPipeline
    from rpgkit.deploy.session import command_source, load_locomotion_slot, load_skill_library

    skills = load_skill_library(policy, motions, skill_list(only))
    pipe = ControlPipeline(skills, load_locomotion_slot(locomotion))
    return skills, pipe, command_source(str(script) if script else None, keyboard, gamepad, skills.names)


def register(app: typer.Typer) -> None:
    deploy_app = typer.Typer(
        help="Run skills and locomotion like a game: sim, ONNX export, robot.", no_args_is_help=True
    )
    app.add_typer(deploy_app, name="deploy")

    policy_help = (
        "Skills: gated bundle (.pt) or gating run folder, expert run folder, or a YAML manifest "
        "{skills: [{name, motion, policy}]}."
    )
    skills_help = "Comma-separated skills of --policy to offer (default: all); an expert run then loads only these."
    loco_help = (
        "Locomotion policy: 'stand' (rpgkit's own stand policy), an rpgkit .pt / locomotion .onnx, "
        "or ASAP's dec_loco_g1_29dof.onnx."
    )

    @deploy_app.command("sim")
    def sim(
        policy: str = typer.Option(..., help=policy_help),
        only: str = typer.Option(None, "--skills", help=skills_help),
        locomotion: str = typer.Option("stand", help=loco_help),
        script: Path = typer.Option(None, help="Timeline YAML (time -> command), e.g. datasets/samples/combo.yaml."),
        keyboard: bool = typer.Option(False, help="Keys 1..9 hold skills, wasd/qe walk, x e-stop (terminal)."),
        gamepad: str = typer.Option(None, help="Joystick device (/dev/input/jsN) or 'auto'."),
        motions: Path = typer.Option(None, help="Reference motions of expert checkpoints (if the run lacks them)."),
        video: Path = typer.Option(None, help="Offscreen MP4 of the session."),
        viewer: bool = typer.Option(
            None, help="MuJoCo viewer in real time (default: on when a display exists and no --video is asked for)."
        ),
        duration: float = typer.Option(None, help="Stop after this many seconds [s]."),
        report: Path = typer.Option(None, help="JSON with falls and switch latencies."),
        plot: Path = typer.Option(None, help="PNG: mode timeline and gate weights."),
        video_fps: int = typer.Option(25, help="Video frame rate."),
    ) -> None:
        """Play skills on button hold over locomotion in MuJoCo (50 Hz control, PD at 500 Hz)."""
        with user_errors():
            from rich.console import Console

            from rpgkit.deploy.driver import SimConfig, run_sim
            from rpgkit.deploy.session import write_report

            check_deploy_sim_args([Path(policy), motions, script, Path(locomotion)], video, report, plot, duration,
                                  video_fps)
            skills, pipe, source = _pipeline(policy, motions, locomotion, script, keyboard, gamepad, only)
            show = viewer if viewer is not None else (bool(os.environ.get("DISPLAY")) and video is None)
            rep = run_sim(
                pipe,
                source,
                SimConfig(video_fps=video_fps, realtime=show or keyboard or bool(gamepad)),
                duration=duration,
                video=video,
                viewer=show,
            )
            write_report(rep, report, plot)
            s = rep.summary()
            con = Console()
            con.print(
                f"skills {list(skills.names)}; locomotion {pipe.locomotion.name}; {s['duration_s']} s simulated; "
                f"falls: {s['falls']} {s['fall_times_s'] or ''}"
            )
            for e in s["switches"]:
                con.print(
                    f"  {e['time_s']:7.2f} s  {e['from']:>10} -> {e['to']:<10}  response {e['response_ms']} ms"
                    f"  settled after {e['settle_ms']} ms"
                )
            for p in (video, report, plot):
                if p:
                    con.print(f"wrote {p}")

    @deploy_app.command("export")
    def export(
        run_dir: Path = typer.Argument(..., help="Gating run folder / bundle, or an expert run folder (--skill)."),
        out: Path = typer.Option(..., "-o", "--out", help="Output .onnx."),
        skill: str = typer.Option(None, help="Export this expert of an expert run instead of a gate."),
        check: bool = typer.Option(True, help="Check ONNX vs torch on random observations (max |diff| < 1e-5)."),
    ) -> None:
        """Export a gated policy or one expert to ONNX with its metadata (joints, gains, pose, obs layout)."""
        with user_errors():
            from rpgkit.deploy.export import export_run

            check_export_args(run_dir, out)
            path, meta, err = export_run(run_dir, out, skill=skill, check=check)
            typer.echo(
                f"wrote {path}: {meta.kind} policy, {meta.obs_dim} observations -> {meta.action_dim} "
                f"actions, skills {list(meta.skills)}" + (f"; ONNX vs torch max |diff| {err:.2e}" if check else "")
            )

    @deploy_app.command("robot")
    def robot(
        policy: str = typer.Option(..., help=policy_help),
        only: str = typer.Option(None, "--skills", help=skills_help),
        locomotion: str = typer.Option("stand", help=loco_help),
        interface: str = typer.Option("eth0", help="Network interface wired to the G1."),
        dry_run: bool = typer.Option(True, help="Compute and check every command but send nothing."),
        script: Path = typer.Option(None, help="Timeline YAML."),
        keyboard: bool = typer.Option(False, help="Terminal keys (x = e-stop)."),
        gamepad: str = typer.Option(None, help="Joystick device or 'auto' (Back = e-stop)."),
        motions: Path = typer.Option(None, help="Reference motions of expert checkpoints."),
        duration: float = typer.Option(None, help="Stop after this many seconds."),
    ) -> None:
        """Run the pipeline on a Unitree G1 through unitree_sdk2py (dry run by default)."""
        with user_errors():
            from rpgkit.deploy.bridge import BridgeMode, DryRunDds, RobotBridge, UnitreeSdk2Dds, standing_lowstate
            from rpgkit.deploy.driver import run_robot
            from rpgkit.robot import load_robot

            skills, pipe, source = _pipeline(policy, motions, locomotion, script, keyboard, gamepad, only)
            r = load_robot("g1_23dof")
            dds = DryRunDds(standing_q=standing_lowstate(r, 0.0).q) if dry_run else UnitreeSdk2Dds(interface)
            bridge = RobotBridge(r, dds)
            seen = run_robot(pipe, bridge, source, duration=duration)
            latched = (f"; latched {bridge.mode.value}: {bridge.reason}"
                       if bridge.mode in (BridgeMode.DAMPING, BridgeMode.ESTOP) else "")
            typer.echo(f"{'dry run' if dry_run else interface}: bridge steps per mode {seen}{latched}")
