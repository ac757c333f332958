"""``rpgkit video``: monocular video -> SMPL human clip (.npz), with optional report and preview."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from rpgkit.commands._checks import check_video_args
from rpgkit.commands._common import user_errors


def register(app: typer.Typer) -> None:
    @app.command("video")
    def video(
        video_path: Path = typer.Argument(..., help="Input video (mp4, avi, mov, webm, mkv)."),
        out: Path = typer.Option(..., "--out", "-o", help="Human clip .npz to write (input of rpgkit retarget)."),
        start: int = typer.Option(0, help="First frame to use."),
        end: int = typer.Option(None, help="Stop before this frame (default: the end of the video)."),
        stride: int = typer.Option(1, help="Use every N-th frame (the clip's fps is the video's / N)."),
        backend: str = typer.Option("mediapipe", help="Pose backend: mediapipe, npz (with --landmarks), "
                                    "onnx (with --model)."),
        model: Path = typer.Option(None, help="ONNX pose model for --backend onnx (contract: rpgkit.video."
                                   "onnx_backend)."),
        landmarks: Path = typer.Option(None, help="Landmark cache .npz: reused when it matches, else written; "
                                       "saved every 10 s and on Ctrl-C, so running the same command again "
                                       "resumes an interrupted run."),
        subject: str = typer.Option("auto", help="Whom to follow: auto (most visible, central, longest present), "
                                    "largest, center, X,Y,W,H (a box in pixels) or N (N-th from the left), or "
                                    "none (the pose model on whole frames)."),
        max_speed: float = typer.Option(6.0, help="m/s: root steps faster than this mark frames as someone else "
                                        "(lost, interpolated); raise it for a sprint."),
        strict: bool = typer.Option(False, "--strict", help="Exit 2 (writing no clip) when the clip is not "
                                    "trustworthy: switches to another person, many lost frames, impossible speed."),
        height: float = typer.Option(None, help="The person's stature in m (default: the pose model's scale)."),
        focal: float = typer.Option(None, help="Camera focal length in px (default: the image diagonal)."),
        cutoff: float = typer.Option(4.0, help="Zero-lag low-pass cut-off for body joints, Hz."),
        no_pin_feet: bool = typer.Option(False, "--no-pin-feet", help="Keep the image's root track as is."),
        report: Path = typer.Option(None, help="Write quality figures (JSON) here."),
        preview: Path = typer.Option(None, help="Write a preview mp4: skeleton over the video + 3D view."),
        plot: Path = typer.Option(None, help="Write a PNG summary: path, feet and contacts, errors, jitter."),
    ) -> None:
        """Fit an SMPL clip (poses, trans, joints, confidence) to the person in a video, on the CPU."""
        console = Console(stderr=True)
        with user_errors():
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            from rpgkit.errors import RpgkitError
            from rpgkit.video import FitConfig, FrameRange, build_report, video_to_clip, write_report
            from rpgkit.video.preview import render_preview
            from rpgkit.video.subject import SubjectSpec

            check_video_args(video_path, out, report, preview, plot, landmarks, backend, model, height, focal,
                             start, stride, cutoff)
            spec = None if subject.strip().lower() == "none" else SubjectSpec.parse(subject)
            frames = FrameRange(start, end, stride)
            cfg = FitConfig(height_m=height, focal_px=focal, joint_cutoff_hz=cutoff, pin_feet=not no_pin_feet,
                            max_root_speed=max_speed)
            kwargs = {"path": landmarks} if backend == "npz" and landmarks is not None else {}
            if backend == "onnx":
                kwargs = {"model": model}
            cache = None if backend == "npz" else landmarks
            cols = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
            with Progress(*cols, console=console, transient=True) as bar:
                task = bar.add_task("pose", total=None)
                run = video_to_clip(video_path, frames, cfg, backend=backend, landmarks_path=cache,
                                    progress=lambda n, total: bar.update(task, completed=n, total=total),
                                    backend_kwargs=kwargs, subject=spec)
            fit = run.fit
            rep = build_report(fit, run.wall_s, run.pose_s or None, run.reused_landmarks, run.tracking)
            doubt = "; ".join(rep["untrustworthy_because"])
            if strict and doubt:
                if report is not None:
                    write_report(rep, report)
                see = f"; see {report}" if report is not None else ""
                raise RpgkitError(f"{video_path}: the clip is not trustworthy ({doubt}); no clip written "
                                  f"(--subject, --start/--end choose whom and when){see}")
            fit.clip.save(out)
            resumed = f" (resumed after frame {run.resumed_frames} of an interrupted run)" if run.resumed_frames else ""
            console.print(f"wrote {out}: {rep['frames']} frames at {rep['fps']:.2f} fps, detected "
                          f"{100 * rep['detected_frac']:.1f}%, {rep['fps_processed']:.1f} frames/s"
                          f"{' (landmarks reused)' if run.reused_landmarks else ''}"
                          f"{resumed}", highlight=False)
            console.print(f"  reprojection {rep['reprojection_px_mean']:.1f} px, jitter {rep['jitter']:.2f} m/s^2, "
                          f"feet on ground {rep['foot_ground_err_mm']:.1f} mm, stature {rep['stature_m']:.2f} m, "
                          f"gravity from {rep['gravity_from']}", highlight=False)
            console.print(f"  subject {rep['subject']}: {rep['lost_frames']} lost frames, {rep['subject_switches']} "
                          f"switches removed, {rep['flipped_frames']} mirrored frames repaired, max root speed "
                          f"{rep['max_root_speed']:.1f} m/s", highlight=False)
            if doubt:
                console.print(f"[bold yellow]warning:[/] {out} may not follow one person: {doubt}", highlight=False)
            if report is not None:
                write_report(rep, report)
                console.print(f"wrote {report}", highlight=False)
            if plot is not None:
                from rpgkit.video.plots import plot_fit

                plot_fit(fit, plot, title=f"{video_path.name}: {rep['frames']} frames")
                console.print(f"wrote {plot}", highlight=False)
            if preview is not None:
                with Progress(*cols, console=console, transient=True) as bar:
                    task = bar.add_task("preview", total=fit.clip.num_frames)
                    render_preview(fit, video_path, preview, frames,
                                   progress=lambda n, total: bar.update(task, completed=n))
                console.print(f"wrote {preview}", highlight=False)
