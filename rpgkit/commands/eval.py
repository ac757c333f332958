"""``rpgkit eval``: sim2sim evaluation of methods on skills, printing the paper's Tables I-III."""

from __future__ import annotations

from pathlib import Path

import typer

from rpgkit.commands._checks import check_eval_args
from rpgkit.commands._common import user_errors


def register(app: typer.Typer) -> None:
    @app.command("eval")
    def eval_(
        method: list[str] = typer.Option(..., "--method", help="NAME=POLICY[,POLICY...]: one policy per skill "
                                         "(hard switching) or one for all; POLICY is asap:PATH, PATH.onnx, "
                                         "PATH.pt, zero or hold. Repeatable."),
        motions: Path = typer.Option(..., help="Reference clips: a motion file, a folder, or a YAML manifest "
                                     "motions: [{file, skill}] (as for rpgkit train)."),
        table: str = typer.Option("tracking", help="tracking (Table I), success (II), smoothness (III) or all."),
        n: int = typer.Option(20, help="Transition trials per skill pair."),
        switch_window: tuple[float, float] = typer.Option((0.2, 0.8), help="Switch times are uniform in this "
                                                          "part of skill a's clip (fractions)."),
        seed: int = typer.Option(0, help="Seed of the random switch times (and observation noise)."),
        config: Path | None = typer.Option(None, help="YAML of Sim2SimConfig fields (sim_dt, obs_noise, "
                                           "control_delay, friction, init, imu_body, ...); flags override it."),
        sim_dt: float | None = typer.Option(None, help="Physics step [s] (default 0.001)."),
        obs_noise: float | None = typer.Option(None, help="Observation noise level (1 = HumanoidVerse training "
                                               "noise; default 0)."),
        delay: float | None = typer.Option(None, help="Control delay [s] (default 0)."),
        friction: float | None = typer.Option(None, help="Floor/foot sliding friction (default 1)."),
        init: str | None = typer.Option(None, help="Initial state: reference (default) or default."),
        track_limit: float | None = typer.Option(None, help="Success rule: a trial fails when the trailing mean "
                                                 "of the worst torso/end-effector position error exceeds this "
                                                 "[m] (default 0.35; inf: success = no fall, the paper's reading)."),
        track_window: float | None = typer.Option(None, help="Success rule: length of that trailing mean [s] "
                                                  "(default 0.5)."),
        track_settle: float | None = typer.Option(None, help="Success rule: tracking of skill b is checked "
                                                  "from this long after the switch [s] (default 0.5)."),
        perturb: bool = typer.Option(False, help="Also run every Table I/II trial under the robustness preset "
                                     "(training-level observation noise, 20 ms delay, friction U[0.5, 1.25], "
                                     "mass/CoM as training DR, pushes; seeded) and report its success too."),
        workers: int | None = typer.Option(None, help="Worker processes for the trials (default: one per CPU)."),
        json_out: Path | None = typer.Option(None, "--json", help="Write the results as JSON (every metric)."),
        md_out: Path | None = typer.Option(None, "--md", help="Write the tables as Markdown."),
        video: Path | None = typer.Option(None, help="Record the tracking rollouts to this MP4."),
        plots: Path | None = typer.Option(None, help="Folder for tracking (and gating-weight) plots."),
        resume: bool = typer.Option(False, help="Reuse the rollouts an interrupted run with the same --json "
                                    "and settings finished (cached beside it: --json r.json -> r.partial.json)."),
    ) -> None:
        """Run the sim2sim evaluator (own PD loop, its own sim rate) and print the paper's tables."""
        with user_errors():
            from rich.console import Console
            from rich.progress import Progress

            from rpgkit.eval import run_eval

            check_eval_args(motions, config, json_out, md_out, video, plots, n, switch_window, sim_dt, delay, friction,
                            obs_noise)
            console = Console(width=max(Console().width, 120))
            with Progress(console=console, transient=True) as bar:
                task = bar.add_task("evaluating", total=None)
                result = run_eval(
                    methods=method, motions=motions, table=table, n=n, seed=seed, sim_dt=sim_dt,
                    obs_noise=obs_noise, control_delay=delay, friction=friction, init=init, json_out=json_out,
                    md_out=md_out, video=video, plots=plots, resume=resume, switch_window=switch_window,
                    sim_config=config, track_limit=track_limit, track_window=track_window,
                    track_settle=track_settle, perturb=perturb, workers=workers,
                    progress=lambda msg: bar.update(task, description=msg),
                )
            for t in result.tables:
                console.print(t)
            for p in result.written:
                console.print(f"wrote {p}")
