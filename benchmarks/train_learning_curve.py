"""Evidence that expert training learns on this CPU: train one expert on a real clip for a fixed budget
and plot mean episode length and tracking reward per iteration.

    nice -n 10 .venv/bin/python benchmarks/train_learning_curve.py \
        --motion ../shared/data/pbhc/Hooks_punch.pkl --out runs/curve_hooks_punch --minutes 60

Writes RUN/metrics.csv (by the runner) and benchmarks/results/train_learning_curve.{png,json}: env
steps/s (median over iterations), wall time, first/last mean episode length, the ratio of the final
episode length to the clip length, and first/last tracking reward. ``--plot-only`` re-plots a run.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def read_metrics(run: Path) -> list[dict]:
    with (run / "metrics.csv").open() as f:
        return [{k: float(v) if v not in ("", "nan") else math.nan for k, v in r.items()} for r in csv.DictReader(f)]


COMPACT_COLUMNS = ("iteration", "env_steps", "wall_s", "env_steps_per_s", "mean_episode_length", "mean_tracking",
                   "mean_reward", "penalty_scale", "body_dist_limit")


def write_compact_csv(run: Path, path: Path) -> None:
    """The headline columns of RUN/metrics.csv (small enough to commit)."""
    rows = read_metrics(run)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COMPACT_COLUMNS)
        for r in rows:
            w.writerow([f"{r.get(c, math.nan):.6g}" for c in COMPACT_COLUMNS])


def smooth(x: list[float], k: int = 20) -> list[float]:
    out, acc = [], []
    for v in x:
        acc.append(v)
        acc = acc[-k:]
        good = [a for a in acc if not math.isnan(a)]
        out.append(sum(good) / len(good) if good else math.nan)
    return out


def summarize(run: Path, clip_s: float, png: Path, title: str) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = read_metrics(run)
    it = [r["iteration"] for r in rows]
    ep = [r["mean_episode_length"] for r in rows]
    tr = [r["mean_tracking"] for r in rows]
    rw = [r["mean_reward"] for r in rows]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    ax[0].plot(it, ep, alpha=0.3, color="C0")
    ax[0].plot(it, smooth(ep), color="C0")
    ax[0].axhline(clip_s / 0.02, ls="--", color="gray", label="clip length")
    ax[0].set(xlabel="iteration", ylabel="mean episode length [control steps]", title="episode length")
    ax[0].legend()
    ax[1].plot(it, tr, alpha=0.3, color="C1")
    ax[1].plot(it, smooth(tr), color="C1")
    ax[1].set(xlabel="iteration", ylabel="weighted mean of exp(-err/sigma)", title="tracking reward")
    ax[2].plot(it, rw, alpha=0.3, color="C2")
    ax[2].plot(it, smooth(rw), color="C2")
    ax[2].set(xlabel="iteration", ylabel="reward per step", title="total reward")
    fig.suptitle(title)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=90)
    n = max(1, len(rows) // 10)
    first_ep = float(np.nanmean(ep[:n])) if rows else math.nan
    last_ep = float(np.nanmean(ep[-n:])) if rows else math.nan
    return {
        "run": str(run),
        "iterations": len(rows),
        "env_steps": int(rows[-1]["env_steps"]) if rows else 0,
        "wall_s": rows[-1]["wall_s"] if rows else 0.0,
        "env_steps_per_s_median": float(np.median([r["env_steps_per_s"] for r in rows])) if rows else math.nan,
        "episode_length_first_10pct": first_ep,
        "episode_length_last_10pct": last_ep,
        "clip_length_steps": clip_s / 0.02,
        "final_episode_length_over_clip": last_ep / (clip_s / 0.02),
        "tracking_first_10pct": float(np.nanmean(tr[:n])) if rows else math.nan,
        "tracking_last_10pct": float(np.nanmean(tr[-n:])) if rows else math.nan,
        "reward_first_10pct": float(np.nanmean(rw[:n])) if rows else math.nan,
        "reward_last_10pct": float(np.nanmean(rw[-n:])) if rows else math.nan,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--motion", default=str(REPO.parent / "shared/data/pbhc/Hooks_punch.pkl"))
    ap.add_argument("--out", default=str(REPO / "runs/curve_hooks_punch"))
    ap.add_argument("--config", default=str(REPO / "benchmarks/train_cpu.yaml"))
    ap.add_argument("--minutes", type=float, default=60.0, help="wall-clock budget")
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--name", default="train_learning_curve")
    args = ap.parse_args()

    import dataclasses

    import torch

    from rpgkit.motionlib import MotionLib
    from rpgkit.train.config import TrainConfig
    from rpgkit.train.runner import train_experts

    run = Path(args.out)
    lib = MotionLib.load(args.motion)
    clip_s = float(lib.lengths[0])
    if not args.plot_only:
        torch.set_num_threads(1)
        cfg = TrainConfig.from_yaml(args.config)
        cfg = cfg.replace(rpg=dataclasses.replace(cfg.rpg, enabled=False), iterations=1_000_000)
        resume = (run / "runner_state.pt").is_file()
        train_experts(args.motion, run, cfg, resume=resume, max_wall_s=args.minutes * 60)
    res = summarize(
        run, clip_s, REPO / f"benchmarks/results/{args.name}.png", f"{Path(args.motion).stem}: one expert, {run.name}"
    )
    (REPO / f"benchmarks/results/{args.name}.json").write_text(json.dumps(res, indent=2))
    write_compact_csv(run, REPO / f"benchmarks/results/{args.name}.csv")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
