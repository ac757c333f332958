"""``rpgkit motion info | convert | cut | clean | lib | render``."""

from __future__ import annotations

import os
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from rpgkit.commands._checks import check_convert_args, check_render_args
from rpgkit.commands._common import user_errors

# MuJoCo picks its GL backend when first imported: make headless rendering work without setup.
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")


def _pick(path: Path, clip: str | None, robot: str | None = None):
    """The one clip of ``path`` (or the one named/numbered ``clip`` of a multi-clip file)."""
    from rpgkit.errors import RpgkitError
    from rpgkit.motionlib import import_motions

    motions = import_motions(path, robot=robot)
    if clip is None:
        if len(motions) > 1:
            keys = [m.meta.get("key", m.skill) for m in motions]
            raise RpgkitError(f"{path}: holds {len(motions)} clips, pick one with --clip (index or key): {keys}")
        return motions[0]
    for i, m in enumerate(motions):
        if clip in (str(i), m.meta.get("key"), m.meta.get("name"), m.skill):
            return m
    raise RpgkitError(f"{path}: no clip {clip!r}; valid: {[m.meta.get('key', m.skill) for m in motions]}")


def _check_npz_output(src: Path, dst: Path, command: str) -> None:
    """``motion cut`` / ``motion clean`` write one rpgkit .npz, never onto their input."""
    from rpgkit.errors import RpgkitError

    if dst.resolve() == src.resolve():
        raise RpgkitError(f"{dst}: the output would overwrite the input; choose another path")
    if dst.suffix.lower() != ".npz":
        raise RpgkitError(f"{dst}: motion {command} writes an rpgkit .npz; give the output a .npz name")


def register(app: typer.Typer) -> None:
    motion_app = typer.Typer(help="Robot reference motions: inspect, convert, render.", no_args_is_help=True)
    app.add_typer(motion_app, name="motion")

    @motion_app.command("info")
    def info(
        file: Path = typer.Argument(..., help="Motion file: .npz (rpgkit/mjlab), .pkl (ASAP/PBHC/GMR), .csv."),
        clip: str = typer.Option(None, help="Clip index or key in a multi-clip .pkl."),
        all_joints: bool = typer.Option(True, "--all-joints/--violations-only", help="List every joint."),
    ) -> None:
        """Frame rate, duration, joint ranges vs limits, peak joint speed, foot-contact share."""
        with user_errors():
            from rpgkit.motionlib.summary import motion_stats

            s = motion_stats(_pick(file, clip))
        console = Console(width=max(Console().width, 120))
        console.print(f"[bold]{file}[/]  skill {s.skill!r}  robot {s.robot}")
        console.print(f"fps {s.fps:g}  duration {s.duration:.3f} s  frames {s.num_frames}  "
                      f"root height {s.root_height[0]:.3f}..{s.root_height[1]:.3f} m  travel {s.root_travel:.2f} m")
        console.print(f"foot contact share: left {s.contact_share[0]:.0%}, right {s.contact_share[1]:.0%} "
                      f"({s.contact_source}; {s.contact_unknown_frames} frames unknown)")
        table = Table(title=f"joints ({len(s.joints)}), radians")
        for col in ("joint", "min", "max", "lower", "upper", "viol. frames", "max excess", "peak speed", "vel limit"):
            table.add_column(col, justify="left" if col == "joint" else "right")
        for j in s.joints:
            if not all_joints and not j.violation_frames:
                continue
            bad = "[red]" if j.violation_frames else ""
            fast = "[red]" if j.peak_speed > j.velocity_limit else ""
            table.add_row(j.name, f"{j.min:+.3f}", f"{j.max:+.3f}", f"{j.lower:+.3f}", f"{j.upper:+.3f}",
                          f"{bad}{j.violation_frames}", f"{bad}{j.max_excess:.3f}", f"{fast}{j.peak_speed:.2f}",
                          f"{j.velocity_limit:.0f}")
        if table.row_count:
            console.print(table)
        v = s.violations
        peak = max(s.joints, key=lambda j: j.peak_speed)
        console.print(f"joint-limit violations: {len(v)} joints" + (f" ({', '.join(j.name for j in v)})" if v else ""))
        console.print(f"peak joint speed: {peak.peak_speed:.2f} rad/s ({peak.name})")

    @motion_app.command("convert")
    def convert(
        src: Path = typer.Argument(..., help="Input motion (any importer)."),
        dst: Path = typer.Argument(..., help="Output: .npz rpgkit, .pkl ASAP/PBHC, .csv LAFAN-G1."),
        fmt: str = typer.Option("auto", "--format", help="auto (by extension), rpgkit, asap, mjlab, lafan_csv, gmr."),
        robot: str = typer.Option(None, help="Convert to this G1 variant (g1_23dof drops the wrists)."),
        clip: str = typer.Option(None, help="Clip index or key of a multi-clip .pkl (default: all for .pkl out)."),
        bodies: bool = typer.Option(True, help="Store our FK body poses in rpgkit .npz output."),
    ) -> None:
        """Convert a motion between formats (written atomically)."""
        with user_errors():
            from rpgkit.motionlib import export_motion, import_motions

            check_convert_args(src, dst)
            if clip is None and (fmt == "asap" or (fmt == "auto" and dst.suffix.lower() == ".pkl")):
                motions = import_motions(src, robot=robot)
            else:
                motions = [_pick(src, clip, robot)]
            if bodies and (fmt == "rpgkit" or (fmt == "auto" and dst.suffix.lower() == ".npz")):
                motions = [m.with_bodies() for m in motions]
            out = export_motion(motions if len(motions) > 1 else motions[0], dst, fmt=fmt)
        m = motions[0]
        Console().print(f"wrote {out} ({len(motions)} clip{'s' if len(motions) > 1 else ''}, {m.robot}, "
                        f"{m.num_frames} frames at {m.fps:g} fps)")

    @motion_app.command("cut")
    def cut(
        src: Path = typer.Argument(..., help="Input motion (any importer)."),
        dst: Path = typer.Argument(..., help="Output .npz (rpgkit schema)."),
        start: float = typer.Option(..., help="First kept time [s]."),
        end: float = typer.Option(None, help="Last kept time [s] (default: the clip's end)."),
        skill: str = typer.Option(None, help="Skill label of the output (default: the input's)."),
        clip: str = typer.Option(None, help="Clip index or key in a multi-clip .pkl."),
    ) -> None:
        """Keep the frames between --start and --end (e.g. one slash of a long mocap take)."""
        from dataclasses import replace

        with user_errors():
            from rpgkit.motionlib import export_motion

            _check_npz_output(src, dst, "cut")
            m = _pick(src, clip)
            if m.body_pos_w is None:
                m = m.with_bodies()
            m = m.cut(start, end)
            if skill:
                m = replace(m, skill=skill)
            out = export_motion(m, dst)
        Console().print(f"wrote {out} ({m.num_frames} frames, {m.duration:.2f} s at {m.fps:g} fps, skill {m.skill!r})")

    @motion_app.command("clean")
    def clean(
        src: Path = typer.Argument(..., help="Input motion (any importer)."),
        out: Path = typer.Option(..., "-o", "--out", help="Output .npz (rpgkit schema)."),
        report: Path = typer.Option(None, help="Write the cleaning report here (.json)."),
        clip: str = typer.Option(None, help="Clip index or key in a multi-clip .pkl."),
    ) -> None:
        """Remove foot skating: pin stance feet, re-shape swings, re-solve the leg joints only."""
        import json

        with user_errors():
            from rpgkit.atomic import write_text_atomic
            from rpgkit.errors import RpgkitError
            from rpgkit.motionlib import export_motion
            from rpgkit.motionlib.feet import clean_feet

            _check_npz_output(src, out, "clean")
            if report is not None and report.suffix.lower() != ".json":
                raise RpgkitError(f"{report}: --report writes JSON; give it a .json name")
            m = _pick(src, clip)
            if m.body_pos_w is None:
                m = m.with_bodies()
            cleaned, rep = clean_feet(m)
            path = export_motion(cleaned, out)
            if report is not None:
                write_text_atomic(report, json.dumps({"input": str(src), **rep}, indent=1))
        skate = ", ".join(f"{side} {v['skate_contact_m']['before']:.2f} -> {v['skate_contact_m']['after']:.3f} m"
                          for side, v in rep["feet"].items())
        Console().print(f"wrote {path}: foot travel while in contact {skate}")

    @motion_app.command("lib")
    def lib(
        source: list[Path] = typer.Argument(..., help="Motion files, folders or a YAML manifest."),
        robot: str = typer.Option("g1_23dof", help="G1 variant the library serves."),
    ) -> None:
        """Load sources as a MotionLib (what training sees): motions, skills, frames, lengths."""
        with user_errors():
            from rpgkit.motionlib import MotionLib

            ml = MotionLib.load([str(p) for p in source] if len(source) > 1 else source[0], robot=robot)
        table = Table(title=f"{ml.num_motions} motions, {len(ml.skill_names)} skills ({robot})")
        for col in ("id", "name", "skill", "frames", "fps", "length [s]"):
            table.add_column(col, justify="right" if col in ("id", "frames", "fps", "length [s]") else "left")
        for i in range(ml.num_motions):
            table.add_row(str(i), ml.names[i], ml.skills[i], str(int(ml.num_frames[i])), f"{float(ml.fps[i]):g}",
                          f"{float(ml.lengths[i]):.2f}")
        Console(width=max(Console().width, 120)).print(table)
        Console().print(f"skills: {', '.join(ml.skill_names)}")

    @motion_app.command("render")
    def render(
        file: Path = typer.Argument(..., help="Motion file."),
        out: Path = typer.Option(..., "-o", "--out", help="Output: .mp4 or .gif video, or .png contact sheet."),
        clip: str = typer.Option(None, help="Clip index or key in a multi-clip .pkl."),
        width: int = typer.Option(640), height: int = typer.Option(480),
        fps: float = typer.Option(None, help="Output frame rate (default: the motion's)."),
        azimuth: float = typer.Option(135.0, help="Camera azimuth [deg]."),
        distance: float = typer.Option(3.0, help="Camera distance [m]."),
        shadows: bool = typer.Option(False, help="Shadows and reflections (about 3x slower with software GL)."),
    ) -> None:
        """Kinematic playback on the G1 model (MuJoCo offscreen; MUJOCO_GL=egl), tracking camera.

        A .png output is a contact sheet of 8 evenly spaced frames."""
        with user_errors():
            from rpgkit.motionlib.render import RenderConfig, render_motion

            check_render_args(file, out, width, height, fps)
            m = _pick(file, clip)
            if out.suffix.lower() == ".png" and (width, height) == (640, 480):
                width, height = 320, 240  # default tile size of a sheet
            cfg = RenderConfig(width=width, height=height, fps=fps, azimuth=azimuth, distance=distance,
                               shadows=shadows)
            path = render_motion(m, out, cfg)
        Console().print(f"wrote {path} ({m.duration:.2f} s, {width}x{height})")
