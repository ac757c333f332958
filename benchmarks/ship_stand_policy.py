"""Ship rpgkit's stand policy: strip an expert checkpoint of ``rpgkit train experts`` (stand clip) to what
``ExpertPolicy`` needs and write ``rpgkit/assets/stand.pt``; then check it in the pipeline's MuJoCo
session (500 Hz explicit PD): how long it stands, against the zero-action PD stance measured in the
same run.

    python benchmarks/ship_stand_policy.py runs/stand/experts/stand/latest.pt [--seconds 20]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "rpgkit" / "assets" / "stand.pt"
KEEP = ("actor_state_dict", "obs_layout", "joint_names", "skill", "kp", "kd", "action_scale", "default_joint_pos",
        "robot", "gains", "config", "iteration", "git_revision", "actor_hidden_dims", "activation", "version")


def stand_time(policy, seconds: float) -> float:
    """Seconds until the first fall (or ``seconds``) with ``policy`` in the locomotion slot, no command."""
    from rpgkit.deploy.driver import SimConfig
    from rpgkit.policy.interface import PolicyInput

    sim = SimConfig().world()
    sim.reset(policy.control.default_joint_pos)
    policy.reset()
    last = np.zeros(23)
    t = 0.0
    while t < seconds:
        m = sim.measure()
        out = policy.act(PolicyInput.of(m, time=t, skill=0, last_action=last))
        last = out.action
        sim.step_pd(out.joint_target, policy.control.kp, policy.control.kd, 10)  # 0.02 s at 500 Hz
        t += 0.02
        if sim.fallen():
            break
    return round(t, 2)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    from rpgkit.deploy.session import StandLocomotion
    from rpgkit.policy.checkpoint import atomic_torch_save
    from rpgkit.policy.interface import ZeroActionPolicy
    from rpgkit.policy.tracking_policy import load_tracking_policy
    from rpgkit.robot import load_robot

    ck = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    slim = {k: ck[k] for k in KEEP if k in ck}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    atomic_torch_save(slim, OUT)
    stand = StandLocomotion(load_tracking_policy(OUT, motions=REPO / "rpgkit/assets/stand.npz"))
    zero = ZeroActionPolicy(load_robot("g1_23dof", gains="pbhc", default_pose="pbhc"))
    ts, tz = stand_time(stand, args.seconds), stand_time(zero, args.seconds)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e6:.2f} MB, iteration {slim.get('iteration')}); "
          f"stands {ts} s (of {args.seconds}) vs zero-action PD {tz} s: x{ts / max(tz, 1e-9):.1f}")


if __name__ == "__main__":
    main()
