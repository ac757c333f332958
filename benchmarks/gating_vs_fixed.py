"""A trained gate against the fixed blends it could have been, in the gating training env.

    python benchmarks/gating_vs_fixed.py --run runs/rpg_gate_stand [--steps 500] [--num-envs 32]

Same env, same seeds (RPG transitions and time jumps on, domain randomization on), one fresh env per
policy so every policy meets the same random stream:

- ``uniform``: every expert weighted 1/N in both halves, the gate's starting point (its last layer
  starts at zero);
- ``own``: the commanded skill's expert alone in both halves (hard switching, as a button would);
- ``gate``: the trained gate (deterministic: softmax of its mean logits).

Prints and writes ``benchmarks/results/gating_vs_fixed.json``: per policy the gating reward per control
step (the w^g terms plus the task-ID term, what PPO maximized), the env part alone, falls per 1000
control steps, and the expert-reward tracking score (weighted mean of the exp tracking terms, 0..1).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
import yaml

REPO = Path(__file__).resolve().parents[1]


def evaluate(run: Path, strategy: str, steps: int, num_envs: int, seed: int) -> dict:
    import dataclasses

    from rpgkit.policy.gating import mix_expert_actions, read_bundle
    from rpgkit.train.gate_env import GateEnv
    from rpgkit.train.gating_runner import GatingConfig, build_gating_env
    from rpgkit.train.rewards import TRACKING_TERMS

    saved = yaml.safe_load((run / "config.yaml").read_text())
    cfg = dataclasses.replace(GatingConfig.from_dict(saved["gating"]), num_envs=num_envs, seed=seed)
    env, pol, ckpts, motions, _ = build_gating_env(saved["experts"], cfg, saved.get("motions"), saved["skills"])
    if strategy == "gate":
        pol.gate.load_state_dict(read_bundle(run / "gating" / "latest.pt")["gate_state_dict"])
    pol.eval()
    helper = GateEnv(env, pol, cfg.task_reward_weight)  # the task-ID term (the env itself is stepped directly)
    torch.manual_seed(seed)
    M = pol.num_experts
    w_track = torch.tensor([cfg.rewards.weights[k] for k in TRACKING_TERMS])
    tot = env_tot = track = 0.0
    falls = 0
    obs = env.get_observations()
    t0 = time.perf_counter()
    with torch.no_grad():
        for _ in range(steps):
            g = torch.cat([obs["policy"], pol.task_onehot(env.skill)], dim=-1)
            c = pol.task_onehot(env.skill)
            if strategy == "uniform":
                w = torch.full((g.shape[0], 2, M), 1.0 / M)
            elif strategy == "own":
                w = torch.stack([c, c], dim=1)
            else:
                w = pol.gate(g)
            a = mix_expert_actions(pol.expert_actions(g), w, pol.upper_ids, pol.lower_ids)
            obs, rew, dones, extras = env.step(a)
            r_task = helper.task_reward(w)
            tot += float((rew + r_task).mean())
            env_tot += float(rew.mean())
            terms = torch.stack([extras["reward_terms"][k] for k in TRACKING_TERMS], dim=-1)
            track += float(((terms * w_track).sum(-1) / w_track.sum()).mean())
            falls += int(extras["terminated"].sum())
    env.close()
    n = steps * num_envs
    return {
        "reward_per_step": tot / steps,
        "env_reward_per_step": env_tot / steps,
        "falls_per_1000_steps": 1000.0 * falls / n,
        "tracking": track / steps,
        "wall_s": time.perf_counter() - t0,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", type=Path, required=True, help="gating run folder (rpgkit train gating --out)")
    ap.add_argument("--steps", type=int, default=500, help="control steps per world")
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--seed", type=int, default=123)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks/results/gating_vs_fixed.json")
    args = ap.parse_args()
    res = {s: evaluate(args.run, s, args.steps, args.num_envs, args.seed) for s in ("uniform", "own", "gate")}
    for s, r in res.items():
        print(
            f"{s:8s} gating reward/step {r['reward_per_step']:+.4f}  env part {r['env_reward_per_step']:+.4f}  "
            f"falls/1000 steps {r['falls_per_1000_steps']:.1f}  tracking {r['tracking']:.3f}"
        )
    u, g = res["uniform"], res["gate"]
    print(
        f"gate vs uniform start: reward/step {g['reward_per_step'] - u['reward_per_step']:+.4f}, "
        f"falls ratio {g['falls_per_1000_steps'] / max(u['falls_per_1000_steps'], 1e-9):.2f}"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps({"run": str(args.run), "steps": args.steps, "num_envs": args.num_envs, **res}, indent=2)
    )


if __name__ == "__main__":
    main()
