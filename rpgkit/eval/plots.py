"""Figures of an evaluation: joint tracking against the reference, and gating weights over time.

Both write PNGs with matplotlib's Agg backend (no display needed) through a temp file + rename.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rpgkit.atomic import atomic_path

# Joints shown by default in a tracking plot: the ones a kick or jump moves most.
DEFAULT_PLOT_JOINTS = ("left_hip_pitch_joint", "left_knee_joint", "right_hip_pitch_joint", "right_knee_joint",
                       "waist_yaw_joint", "waist_pitch_joint", "left_shoulder_pitch_joint", "right_elbow_joint")


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight")
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path


def _switch_lines(ax, rollout) -> None:
    for ts in rollout.schedule.switch_times:
        if ts <= rollout.arrays["time"][-1]:
            ax.axvline(ts, color="k", ls="--", lw=0.8)
    if rollout.fall_time is not None:
        ax.axvline(rollout.fall_time, color="r", lw=1.2)


def plot_tracking(rollout, path: str | Path, joint_names: tuple[str, ...], title: str = "",
                  joints: tuple[str, ...] = DEFAULT_PLOT_JOINTS) -> Path:
    """Robot vs reference angle of ``joints`` and the pelvis height over time, one panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = rollout.arrays
    t = a["time"]
    shown = [j for j in joints if j in joint_names]
    n = len(shown) + 1
    cols = 3
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.4 * rows), sharex=True, squeeze=False)
    for ax, j in zip(axes.flat, shown, strict=False):
        i = joint_names.index(j)
        ax.plot(t, a["ref_joint_pos"][:, i], color="0.5", lw=1.5, label="reference")
        ax.plot(t, a["joint_pos"][:, i], color="C0", lw=1.2, label="robot")
        ax.plot(t, a["joint_target"][:, i], color="C1", lw=0.8, alpha=0.7, label="PD target")
        ax.set_title(j.removesuffix("_joint"), fontsize=9)
        ax.set_ylabel("rad", fontsize=8)
        _switch_lines(ax, rollout)
    ax = axes.flat[len(shown)]
    ax.plot(t, a["ref_root_pos"][:, 2], color="0.5", lw=1.5, label="reference")
    ax.plot(t, a["root_pos"][:, 2], color="C0", lw=1.2, label="robot")
    ax.set_title("pelvis height", fontsize=9)
    ax.set_ylabel("m", fontsize=8)
    _switch_lines(ax, rollout)
    for ax in axes.flat[n:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]", fontsize=8)
    fig.suptitle(title or "joint tracking", fontsize=11)
    return _save(fig, path)


def plot_gating(rollout, path: str | Path, skill_names: tuple[str, ...] = (), title: str = "") -> Path:
    """Gate weights over time: upper-body and lower-body panels (first / second N of the 2N outputs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = rollout.arrays.get("gate_weights")
    if w is None:
        raise ValueError("this rollout has no gate weights (the policy has no gate)")
    t = rollout.arrays["time"]
    n = w.shape[1] // 2
    names = list(skill_names) + [f"expert {k}" for k in range(len(skill_names), n)]
    fig, axes = plt.subplots(2, 1, figsize=(8, 4.8), sharex=True)
    for ax, part, off in zip(axes, ("upper body", "lower body"), (0, n), strict=True):
        for k in range(n):
            ax.plot(t, w[:, off + k], lw=1.3, label=names[k])
        ax.set_ylim(-0.02, 1.02)
        ax.set_ylabel(f"{part} weight")
        _switch_lines(ax, rollout)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[1].set_xlabel("time [s]")
    fig.suptitle(title or "gating weights", fontsize=11)
    return _save(fig, path)


def plot_gating_grid(rollouts: dict[tuple[str, str], object], path: str | Path, skill_names: tuple[str, ...],
                     title: str = "") -> Path:
    """One figure for a gate's transition trials: a panel per pair (row a, column b) with the weights the
    gate gives the expert of ``a`` and the expert of ``b`` (upper body solid, lower body dashed), the switch
    and a fall marked. ``rollouts`` maps ``(a, b)`` to a rollout with gate weights; missing pairs stay empty."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(skill_names)
    rows = [a for a in names if any(k[0] == a for k in rollouts)]
    cols = [b for b in names if any(k[1] == b for k in rollouts)]
    if not rows or not cols:
        raise ValueError("no rollout with gate weights to plot")
    fig, axes = plt.subplots(len(rows), len(cols), figsize=(2.9 * len(cols), 2.1 * len(rows)),
                             sharey=True, squeeze=False, layout="constrained")  # titles clear of the ticks
    for i, a in enumerate(rows):
        for j, b in enumerate(cols):
            ax = axes[i, j]
            r = rollouts.get((a, b))
            if r is None or r.arrays.get("gate_weights") is None:
                ax.axis("off")
                continue
            w, t = r.arrays["gate_weights"], r.arrays["time"]
            n = w.shape[1] // 2
            for k, color in ((names.index(a), "C0"), (names.index(b), "C3")):
                ax.plot(t, w[:, k], color=color, lw=1.1)
                ax.plot(t, w[:, n + k], color=color, lw=1.1, ls="--")
            ax.set_ylim(-0.02, 1.02)
            _switch_lines(ax, r)
            ax.set_title(f"{a} -> {b}" + (" (fell)" if r.fell else ""), fontsize=8)
            ax.tick_params(labelsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]", fontsize=8)
    axes[0, 0].plot([], [], color="C0", label="expert of a")
    axes[0, 0].plot([], [], color="C3", label="expert of b")
    axes[0, 0].plot([], [], color="0.3", ls="--", label="lower body")
    axes[0, 0].legend(fontsize=6, loc="lower left")
    fig.suptitle(title or "gating weights at the switch (upper body solid, lower body dashed)", fontsize=10)
    return _save(fig, path)
