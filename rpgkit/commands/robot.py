"""``rpgkit robot info``."""

from __future__ import annotations

import typer
from rich.console import Console
from rich.table import Table

from rpgkit.commands._common import user_errors


def register(app: typer.Typer) -> None:
    robot_app = typer.Typer(help="The Unitree G1 model.", no_args_is_help=True)
    app.add_typer(robot_app, name="robot")

    @robot_app.command("info")
    def info(
        variant: str = typer.Option("g1_23dof", help="g1_23dof (wrists locked) or g1_29dof."),
        gains: str = typer.Option("asap", help="PD gain preset: asap, pbhc or hold."),
    ) -> None:
        """Joints with limits, gains and default pose; bodies and tracked points."""
        with user_errors():
            from rpgkit.robot import load_robot

            robot = load_robot(variant, gains=gains)
            m = robot.mj_model
        table = Table(title=f"{variant}: {robot.num_joints} joints, mass {m.body_mass.sum():.2f} kg, "
                      f"sim dt {m.opt.timestep} s")
        for col in ("#", "joint", "lower", "upper", "effort", "vel", "kp", "kd", "armature", "default", "part"):
            table.add_column(col, justify="right" if col not in ("joint", "part") else "left")
        upper = set(robot.upper_body_joint_ids.tolist())
        for i, n in enumerate(robot.joint_names):
            table.add_row(str(i), n, f"{robot.joint_lower[i]:.3f}", f"{robot.joint_upper[i]:.3f}",
                          f"{robot.effort_limit[i]:.0f}", f"{robot.velocity_limit[i]:.0f}", f"{robot.kp[i]:g}",
                          f"{robot.kd[i]:g}", f"{robot.armature[i]:.4f}", f"{robot.default_joint_pos[i]:+.2f}",
                          "upper" if i in upper else "lower")
        console = Console(width=max(Console().width, 130))
        console.print(table)
        console.print(f"tracked points ({len(robot.tracked_point_names)}): {', '.join(robot.tracked_point_names)}")
