"""``rpgkit demo``."""

from __future__ import annotations

from pathlib import Path

import typer

from rpgkit.commands._common import user_errors


def register(app: typer.Typer) -> None:
    @app.command("demo")
    def demo(
        out: Path = typer.Option(Path("out/demo"), "--out", "-o", help="Output folder."),
        quick: bool = typer.Option(False, help="Tiny training budget (for tests)."),
        video: bool = typer.Option(True, help="Render videos (MuJoCo offscreen, MUJOCO_GL=egl)."),
    ) -> None:
        """Run the main job end to end on the bundled sample (datasets/samples/)."""
        with user_errors():
            from rpgkit.demo import DemoConfig, run_demo

            summary = run_demo(DemoConfig(out=out, quick=quick, video=video))
        failed = [k for k, v in summary.items() if v.get("fell")]
        if failed:
            raise typer.Exit(code=1)
