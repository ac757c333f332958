"""Write ``rpgkit/assets/stand.npz``: the G1 (23-DOF, PBHC default pose) standing still for 10 s.

The clip the rpgkit stand policy is trained to track (``rpgkit train experts --baseline``); the pelvis
height puts the feet's contact spheres on the floor.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rpgkit.deploy.driver import SimConfig
from rpgkit.motionlib import RobotMotion
from rpgkit.robot import load_robot

OUT = Path(__file__).resolve().parents[1] / "rpgkit" / "assets" / "stand.npz"


def main(seconds: float = 10.0, fps: float = 30.0) -> None:
    robot = load_robot("g1_23dof", gains="pbhc", default_pose="pbhc")
    sim = SimConfig().world()
    sim.reset(robot.default_joint_pos)
    z = float(sim.data.qpos[2])
    n = int(seconds * fps) + 1
    motion = RobotMotion(fps=fps, robot="g1_23dof", joint_names=robot.joint_names,
                         joint_pos=np.tile(robot.default_joint_pos, (n, 1)), root_pos=np.tile([0.0, 0.0, z], (n, 1)),
                         root_quat=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), skill="stand",
                         source="rpgkit benchmarks/make_stand_clip.py (PBHC default pose)").with_bodies()
    motion.save(OUT)
    print(f"wrote {OUT}: {n} frames at {fps} fps, pelvis height {z:.3f} m")


if __name__ == "__main__":
    main()
