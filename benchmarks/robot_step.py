"""Cost of one ``mj_step`` of the rpgkit G1 (primitive foot contacts, meshes visual only).

Baseline measured in the same run: the raw example-robot-data URDF compiled by MuJoCo as shipped
(mesh collision geoms everywhere) with a free base and a floor. Prints medians of several repeats.
"""

from __future__ import annotations

import statistics
import time

import mujoco
import numpy as np

from rpgkit.robot import load_robot
from rpgkit.robot.model import example_robot_data_dir, g1_urdf_path


def _raw_urdf_model() -> mujoco.MjModel:
    urdf = g1_urdf_path().read_text().replace(
        '<robot name="g1_29dof_rev_1_0">',
        f'<robot name="g1"><mujoco><compiler meshdir="{example_robot_data_dir() / "meshes"}" '
        'discardvisual="true" strippath="true"/></mujoco>', 1)
    spec = mujoco.MjSpec.from_string(urdf)
    spec.body("pelvis").add_freejoint()
    spec.body("pelvis").pos = [0, 0, 0.8]
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
    spec.option.timestep = 0.005
    return spec.compile()


def _step_cost_us(m: mujoco.MjModel, qpos0: np.ndarray, ctrl: np.ndarray | None = None,
                  steps: int = 2000, repeats: int = 7) -> float:
    d = mujoco.MjData(m)
    costs = []
    for _ in range(repeats):
        mujoco.mj_resetData(m, d)
        d.qpos[: len(qpos0)] = qpos0
        if ctrl is not None:
            d.ctrl[:] = ctrl
        mujoco.mj_step(m, d, nstep=200)  # settle into contact first
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=steps)
        costs.append((time.perf_counter() - t0) / steps * 1e6)
    return statistics.median(costs)


def main() -> None:
    results = {}
    for variant in ("g1_23dof", "g1_29dof"):
        robot = load_robot(variant, gains="hold")
        m = robot.mj_model
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        ctrl = np.zeros(m.nu)
        ctrl[robot.mj_indices().actuator] = robot.default_joint_pos  # PD holds the default pose
        results[variant] = _step_cost_us(m, d.qpos.copy(), ctrl)
    raw = _raw_urdf_model()
    base = _step_cost_us(raw, np.array([0, 0, 0.8, 1, 0, 0, 0]))
    print(f"{'model':<28}{'mj_step [us, median]':>22}{'vs raw URDF':>14}")
    for variant, us in results.items():
        print(f"{variant + ' (rpgkit)':<28}{us:>22.1f}{base / us:>13.2f}x")
    print(f"{'raw URDF, mesh collisions':<28}{base:>22.1f}{1.0:>13.2f}x")
    print(f"=> {1e6 / results['g1_23dof']:.0f} mj_step/s on one core for g1_23dof; one 50 Hz control step = 4 mj_step")


if __name__ == "__main__":
    main()
