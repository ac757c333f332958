"""``rpgkit retarget``: human motion (AMASS/SMPL npz, BVH, GVHMR, rpgkit clip) -> G1 robot motion."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco: previews render headless

import typer
from rich.console import Console
from rich.table import Table

from rpgkit.commands._checks import check_retarget_args
from rpgkit.commands._common import user_errors

_UNITS = {"pos_err_mean_mm": "mm", "pos_err_max_mm": "mm", "penetration_max_mm": "mm",
          "max_joint_vel": "rad/s", "max_joint_acc": "rad/s²", "fps_processed": "frames/s"}


def _report_table(title: str, report: dict) -> Table:
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for k, v in report.items():
        if k in ("input", "output"):
            continue
        table.add_row(k, "—" if v is None else f"{v:g}" if isinstance(v, float) else str(v), _UNITS.get(k, ""))
    return table


def register(app: typer.Typer) -> None:
    @app.command("retarget")
    def retarget(
        input: Path = typer.Argument(..., help="Human motion file, or a folder of them (.npz, .bvh, .pt)."),
        out: Path = typer.Option(None, "-o", "--out", help="Output .npz (default INPUT_g1.npz), or folder."),
        fmt: str = typer.Option("auto", "--format", help="auto, amass, bvh, gvhmr or clip."),
        body_model: Path = typer.Option(None, "--body-model", help="SMPL/SMPL-H/SMPL-X model file or folder."),
        height: float = typer.Option(None, "--height", help="Subject stature in metres (built-in SMPL skeleton)."),
        skill: str = typer.Option(None, "--skill", help="Skill label (default: from the file name)."),
        robot: str = typer.Option("g1_23dof", "--robot", help="g1_23dof or g1_29dof."),
        report: Path = typer.Option(None, "--report", help="Write the quality report as JSON here."),
        preview: Path = typer.Option(None, "--preview", help="Write an mp4 of the human beside the robot."),
        workers: int = typer.Option(1, "--workers", help="Parallel processes for folder input."),
        bvh_preset: str = typer.Option("auto", "--bvh-preset", help="BVH names: auto, bandai, lafan1, cmu."),
        bvh_map: str = typer.Option(None, "--bvh-map", help="BVH mapping 'pelvis=Hips,left_hip=...' or .json."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Folder input: redo existing outputs."),
        solver: str = typer.Option("qp", "--solver", help="IK solver: qp (fast, default) or mink (cross-check)."),
    ) -> None:
        """Retarget human motion to the G1 (contact-aware IK) and print a quality report."""
        console = Console()
        with user_errors():
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

            from rpgkit.errors import RpgkitError
            from rpgkit.human.bvh import parse_mapping
            from rpgkit.retarget import RetargetConfig
            from rpgkit.retarget.batch import ReadOptions, retarget_file, retarget_folder

            mapping = parse_mapping(bvh_map)
            read = ReadOptions(fmt=fmt, height=height, body_model=str(body_model) if body_model else None,
                               bvh_preset=bvh_preset, bvh_map=tuple(mapping.items()) if mapping else None)
            cfg = RetargetConfig(robot=robot, solver=solver)
            if not input.exists():
                raise RpgkitError(f"{input}: no such file or folder")
            check_retarget_args(input, out, report, preview, body_model, bvh_map, height, workers)
            columns = ("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                       TimeRemainingColumn())
            if input.is_dir():
                dst = out or input.with_name(f"{input.name}_g1")
                with Progress(*columns, console=console) as bar:
                    task = bar.add_task("retargeting", total=None)

                    def done(path, rep, err, n, total):
                        bar.update(task, completed=n, total=total)
                        if err:
                            bar.console.print(f"[red]failed[/] {path}: {err}", highlight=False)

                    results = retarget_folder(input, dst, cfg, read, skill, workers, overwrite, report, done)
                table = Table(title=f"{input} -> {dst}")
                for col in ("file", "frames", "pos_err_mean_mm", "foot_slide_frac", "penetration_frac",
                            "float_frac", "self_collision_frames", "fps_processed"):
                    table.add_column(col, justify="left" if col == "file" else "right")
                skipped = [p for p, r in results.items() if "skipped" in r]
                for path, rep in results.items():
                    if "skipped" in rep:
                        continue
                    if "error" in rep:
                        table.add_row(Path(path).name, "failed", *[""] * 6)
                        continue
                    table.add_row(Path(path).name, *[str(rep[k]) for k in ("frames", "pos_err_mean_mm",
                                  "foot_slide_frac", "penetration_frac", "float_frac", "self_collision_frames",
                                  "fps_processed")])
                if len(skipped) < len(results):
                    console.print(table)
                if skipped:
                    console.print(f"skipped {len(skipped)} file(s): output exists (use --overwrite to redo)")
                failed = [p for p, r in results.items() if "error" in r]
                if failed:
                    raise RpgkitError(f"{len(failed)} of {len(results)} files failed (see above)")
                return
            dst = out or input.with_name(f"{input.stem}_g1.npz")
            with Progress(*columns, console=console, transient=True) as bar:
                task = bar.add_task(f"retargeting {input.name}", total=None)
                result = retarget_file(input, dst, cfg, read, skill, report, preview,
                                       progress=lambda n, total: bar.update(task, completed=n, total=total))
        console.print(_report_table(f"{input.name} -> {dst} (skill {result.motion.skill!r})", result.report))
        if report:
            console.print(f"report: {report}")
        if preview:
            console.print(f"preview: {preview}")
