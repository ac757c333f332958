"""Learning curves of a multi-expert RPG run (e.g. runs/rpg_fight): per-skill tracking reward and
samples, mean episode length, body-distance curriculum.

    .venv/bin/python benchmarks/train_rpg_curves.py --run runs/rpg_fight --name train_rpg_fight

Writes benchmarks/results/<name>.png and <name>.json (first/last 10% means per skill, env-steps/s
median, wall time).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import yaml
from train_learning_curve import read_metrics, smooth

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", default=str(REPO / "runs/rpg_fight"))
    ap.add_argument("--name", default="train_rpg_fight")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = Path(args.run)
    rows = read_metrics(run)
    skills = yaml.safe_load((run / "config.yaml").read_text())["skills"]
    it = [r["iteration"] for r in rows]
    fig, ax = plt.subplots(1, 4, figsize=(20, 4))
    n = max(1, len(rows) // 10)
    summary = {"run": str(run), "iterations": len(rows), "env_steps": int(rows[-1]["env_steps"]),
               "wall_s": rows[-1]["wall_s"],
               "env_steps_per_s_median": float(np.median([r["env_steps_per_s"] for r in rows])), "skills": {}}
    for k, s in enumerate(skills):
        tr = [r.get(f"{s}/tracking", math.nan) for r in rows]
        rw = [r.get(f"{s}/reward", math.nan) for r in rows]
        ax[0].plot(it, smooth(tr), color=f"C{k}", label=s)
        ax[1].plot(it, smooth(rw), color=f"C{k}", label=s)
        ax[2].plot(it, smooth([r.get(f"{s}/samples", math.nan) for r in rows]), color=f"C{k}", label=s)
        summary["skills"][s] = {"tracking_first_10pct": float(np.nanmean(tr[:n])),
                                "tracking_last_10pct": float(np.nanmean(tr[-n:])),
                                "reward_first_10pct": float(np.nanmean(rw[:n])),
                                "reward_last_10pct": float(np.nanmean(rw[-n:]))}
    ep = [r["mean_episode_length"] for r in rows]
    ax[3].plot(it, ep, alpha=0.3, color="k")
    ax[3].plot(it, smooth(ep), color="k", label="mean episode length [steps]")
    ax3b = ax[3].twinx()
    ax3b.plot(it, [r["body_dist_limit"] for r in rows], color="C3", label="body distance limit [m]")
    summary["episode_length_first_10pct"] = float(np.nanmean(ep[:n]))
    summary["episode_length_last_10pct"] = float(np.nanmean(ep[-n:]))
    ax[0].set(xlabel="iteration", ylabel="weighted mean exp(-err/sigma)", title="tracking reward per expert")
    ax[1].set(xlabel="iteration", ylabel="reward per step", title="reward per expert")
    ax[2].set(xlabel="iteration", ylabel="transitions / iteration", title="samples per expert")
    ax[3].set(xlabel="iteration", title="episodes (all skills)")
    for a in ax[:3]:
        a.legend()
    ax[3].legend(loc="upper left")
    ax3b.legend(loc="lower right")
    fig.suptitle(f"RPG multi-expert training: {run.name}")
    fig.tight_layout()
    out = REPO / "benchmarks/results"
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / f"{args.name}.png", dpi=80)
    (out / f"{args.name}.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
