"""Evidence for the gating policy: learning curve of a gating run and the paper's Fig. 4 (gate weights
over a jump -> punch -> sword swing -> kick command sequence played through the control pipeline).

    python benchmarks/gating_combo.py --run runs/rpg_gate [--script datasets/samples/combo.yaml] \
        [--locomotion PATH] [--out docs] [--video docs/gating_combo.mp4]

Writes ``OUT/gating_learning_curve.png``, ``OUT/gating_combo.png`` and ``OUT/gating_combo.json`` (falls,
switch latencies, and per segment the mean weight of each expert, upper and lower body). Locomotion
defaults to ASAP's dec_loco from ``$RPGKIT_DATA`` when present, else rpgkit's stand policy.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def learning_curve(run: Path, out: Path) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader((run / "metrics.csv").open()))
    it = np.array([float(r["iteration"]) for r in rows])
    cols = {k: np.array([float(r[k]) if r.get(k) not in (None, "") else np.nan for r in rows])
            for k in ("mean_reward", "mean_task_reward", "mean_episode_length", "weight_change")}
    def smooth(y, k=max(1, len(rows) // 30)):  # centred moving average; raw values drawn faintly
        if k <= 1:
            return y
        ok = np.isfinite(y).astype(float)
        return np.convolve(np.nan_to_num(y), np.ones(k), "same") / np.maximum(np.convolve(ok, np.ones(k), "same"), 1)

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.4))
    series = {"reward / step (w^g + task ID)": cols["mean_reward"], "task-ID term / step": cols["mean_task_reward"],
              "w^g env terms / step": cols["mean_reward"] - cols["mean_task_reward"]}
    for (label, y), color in zip(series.items(), ("C0", "C1", "C2"), strict=True):
        ax[0].plot(it, y, color=color, alpha=0.25, lw=0.8)
        ax[0].plot(it, smooth(y), color=color, label=label)
    ax[0].legend(fontsize=8)
    steps = np.diff(np.concatenate([[0.0], [float(r["env_steps"]) for r in rows]]))
    ends = 1000.0 * np.array([float(r["dones"]) for r in rows]) / steps  # falls and time-outs
    ax[1].plot(it, ends, color="C3", alpha=0.25, lw=0.8)
    ax[1].plot(it, smooth(ends), color="C3")
    ax[1].set_title("episodes ended per 1000 env steps (falls + time-outs)")
    ax[2].plot(it, cols["weight_change"])
    ax[2].set_title("mean ||w_t - w_{t-1}||^2 (executed, incl. logit noise)", fontsize=10)
    for a in ax:
        a.set_xlabel("PPO iteration")
    ax[0].set_title(f"gating training ({run.name}, CPU)")
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "gating_learning_curve.png", dpi=110)
    plt.close(fig)
    k = max(1, len(rows) // 5)
    return {"iterations": int(it[-1]), "reward_first": float(np.nanmean(cols["mean_reward"][:k])),
            "reward_last": float(np.nanmean(cols["mean_reward"][-k:])),
            "task_first": float(np.nanmean(cols["mean_task_reward"][:k])),
            "task_last": float(np.nanmean(cols["mean_task_reward"][-k:])),
            "episodes_ended_per_1000_steps_first": float(np.mean(ends[:k])),
            "episodes_ended_per_1000_steps_last": float(np.mean(ends[-k:]))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--script", type=Path, default=REPO / "datasets/samples/combo.yaml")
    ap.add_argument("--locomotion", default=None)
    ap.add_argument("--out", type=Path, default=REPO / "docs")
    ap.add_argument("--video", type=Path, default=None)
    args = ap.parse_args()

    from rpgkit.deploy.commands import ScriptedTimeline
    from rpgkit.deploy.driver import SimConfig, run_sim
    from rpgkit.deploy.pipeline import ControlPipeline
    from rpgkit.deploy.session import load_locomotion_slot, load_skill_library, plot_session

    curve = learning_curve(args.run, args.out)
    loco = args.locomotion
    if loco is None:
        data = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
        dec = data / "asap/policies/dec_loco_g1_29dof.onnx"
        loco = str(dec) if dec.is_file() else "stand"
    skills = load_skill_library(args.run)
    pipe = ControlPipeline(skills, load_locomotion_slot(loco))
    script = ScriptedTimeline.load(args.script)
    script.check_skills(skills.names)
    rep = run_sim(pipe, script, SimConfig(video_fps=10, width=480, height=360), video=args.video)
    plot_session(rep, args.out / "gating_combo.png",
                 title=f"gate weights over {' -> '.join(script.skills)} ({len(rep.falls)} falls)")
    a = rep.arrays
    segments = {}
    if "gate_weights" in a:
        n = a["gate_weights"].shape[1] // 2
        for s in script.skills:
            sel = a["skill"] == s
            if sel.any():
                w = a["gate_weights"][sel]
                segments[s] = {"upper": dict(zip(skills.names, np.round(w[:, :n].mean(0), 3).tolist(), strict=True)),
                               "lower": dict(zip(skills.names, np.round(w[:, n:].mean(0), 3).tolist(), strict=True))}
    result = {"learning_curve": curve, "session": rep.summary(), "mean_weights_per_segment": segments,
              "locomotion": pipe.locomotion.name}
    (args.out / "gating_combo.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
