"""Roll out a trained expert in the training env (1 world, no noise, no randomization, no RPG) from the
clip's first frame, and save a filmstrip PNG (+ an mp4 next to the checkpoint) and tracking figures.

    MUJOCO_GL=egl .venv/bin/python benchmarks/train_expert_rollout.py \
        --expert runs/curve_hooks_punch/experts/Hooks_punch/latest.pt --motion ../shared/data/pbhc/Hooks_punch.pkl

Writes benchmarks/results/<name>.png (robot, with the reference as a translucent ghost) and
<name>.json: steps survived vs clip length, mean joint-angle error [rad], mean body-point error [m].
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import torch

os.environ.setdefault("MUJOCO_GL", "egl")
REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--expert", required=True)
    ap.add_argument("--motion", required=True)
    ap.add_argument("--name", default="train_expert_rollout")
    ap.add_argument("--frames", type=int, default=8, help="filmstrip frames")
    args = ap.parse_args()
    import imageio.v2 as imageio
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    from rpgkit.motionlib import MotionLib
    from rpgkit.motionlib.ground import grounded_library
    from rpgkit.policy import load_expert
    from rpgkit.sim import DomainRandConfig
    from rpgkit.tracking import ObsConfig
    from rpgkit.train import TrainConfig
    from rpgkit.train.env import TrackingEnv

    torch.set_num_threads(1)
    expert = load_expert(args.expert)
    cfg = TrainConfig.from_dict(expert.config)
    cfg = dataclasses.replace(
        cfg,
        num_envs=1,
        obs=ObsConfig(noise_scale=0.0),
        domain_rand=DomainRandConfig(enabled=False),
        rpg=dataclasses.replace(cfg.rpg, enabled=False),
        env=dataclasses.replace(cfg.env, num_threads=1),
    )
    lib = MotionLib.load(args.motion)
    if cfg.env.ground_reference:
        lib = grounded_library(lib)
    env = TrackingEnv(lib, cfg)
    # Start at the clip's first frame (the env's reset draws a random time).
    env.ref_time[:] = 0.0
    s = lib.query(env.motion_id, env.ref_time)
    from rpgkit.tracking.rotations import quat_rotate_inverse

    env.sim.set_state(
        [0],
        *(
            x.double().numpy()
            for x in (
                s.root_pos + torch.tensor([0, 0, 0.01]),
                s.root_quat,
                s.root_lin_vel,
                quat_rotate_inverse(s.root_quat, s.root_ang_vel),
                s.joint_pos,
                s.joint_vel,
            )
        ),
    )
    env._obs = env._compute_obs(torch.tensor([0]))
    model = env.robot.mj_model
    data, ghost = mujoco.MjData(model), mujoco.MjData(model)
    renderer = mujoco.Renderer(model, 368, 480)
    opt = mujoco.MjvOption()
    cam = mujoco.MjvCamera()
    cam.type, cam.distance, cam.elevation, cam.azimuth = mujoco.mjtCamera.mjCAMERA_FREE, 2.2, -10.0, 120.0
    idx = env.robot.mj_indices()
    frames, q_err, p_err = [], [], []
    clip_steps = int(round(float(lib.lengths[0]) / env.dt))
    obs = env.get_observations()
    steps = 0
    for _ in range(clip_steps):
        ref = env._ref
        action = expert(obs["policy"])
        obs, _, dones, ex = env.step(action)
        steps += 1
        st = env.robot_state()
        q_err.append(float((st.joint_pos - ref.joint_pos).abs().mean()))
        p_err.append(float(torch.linalg.norm(st.body_pos - ref.body_pos, dim=-1).mean()))
        data.qpos[:] = env.sim.state[0, env.sim.layout.qpos]
        ghost.qpos[:7] = np.r_[ref.root_pos[0].numpy(), ref.root_quat[0].numpy()]
        ghost.qpos[idx.qpos] = ref.joint_pos[0].numpy()
        mujoco.mj_forward(model, data)
        mujoco.mj_forward(model, ghost)
        cam.lookat[:] = data.qpos[:3]
        renderer.update_scene(data, cam, opt)
        scn = renderer.scene
        n0 = scn.ngeom
        mujoco.mjv_addGeoms(model, ghost, opt, mujoco.MjvPerturb(), mujoco.mjtCatBit.mjCAT_DYNAMIC, scn)
        for g in range(n0, scn.ngeom):
            scn.geoms[g].rgba[:] = [0.2, 0.8, 0.3, 0.3]
        frames.append(renderer.render().copy())
        if dones.any():
            break
    out_dir = Path(args.expert).resolve().parent
    imageio.mimsave(out_dir / f"{args.name}.mp4", frames, fps=int(round(1 / env.dt)))
    pick = np.linspace(0, len(frames) - 1, min(args.frames, len(frames))).astype(int)
    fig, ax = plt.subplots(1, len(pick), figsize=(2.4 * len(pick), 2.2))
    for a, i in zip(np.atleast_1d(ax), pick, strict=True):
        a.imshow(frames[i])
        a.set_title(f"t={(i + 1) * env.dt:.2f}s", fontsize=8)
        a.axis("off")
    fig.suptitle(
        f"{expert.skill} expert (iter {expert.iteration}): robot vs reference (green ghost); "
        f"{steps}/{clip_steps} steps",
        fontsize=9,
    )
    fig.tight_layout()
    res_dir = REPO / "benchmarks/results"
    fig.savefig(res_dir / f"{args.name}.png", dpi=80)
    res = {
        "expert": str(args.expert),
        "iteration": expert.iteration,
        "steps": steps,
        "clip_steps": clip_steps,
        "fell": bool(steps < clip_steps),
        "mean_joint_error_rad": float(np.mean(q_err)),
        "mean_body_point_error_m": float(np.mean(p_err)),
    }
    (res_dir / f"{args.name}.json").write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
