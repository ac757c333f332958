"""One-page PNG summary of a video fit: trajectory, feet and contacts, reprojection, jitter."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rpgkit.human import smpl
from rpgkit.video.fit import VideoFit
from rpgkit.video.grounding import FEET, sole_heights
from rpgkit.video.landmarks import DIRECT_JOINTS
from rpgkit.video.temporal import finite_difference


def plot_fit(fit: VideoFit, path: str | os.PathLike, title: str = "") -> Path:
    """Write a 2x2 figure: root path seen from above, heights with contacts, per-frame reprojection
    error and confidence, and per-joint jitter of the fit against the raw landmarks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    clip, tr = fit.clip, fit.track
    t = np.arange(clip.num_frames) / clip.fps
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    a = ax[0, 0]
    a.plot(clip.joints[:, 0, 0], clip.joints[:, 0, 1], color="k", lw=1.5, label="pelvis")
    for foot, (ankle, _) in enumerate(FEET):
        c = fit.contacts.contact[:, foot]
        a.scatter(clip.joints[c, ankle, 0], clip.joints[c, ankle, 1], s=6,
                  color=("tab:blue", "tab:orange")[foot], label=("left", "right")[foot] + " foot planted")
    a.set_aspect("equal")
    a.set(xlabel="x [m] (towards the camera)", ylabel="y [m]", title="seen from above")
    a.legend(fontsize=8)
    a = ax[0, 1]
    soles = sole_heights(clip.joints, fit.offsets)
    a.plot(t, clip.joints[:, 0, 2], color="k", label="pelvis height")
    for foot in range(2):
        color = ("tab:blue", "tab:orange")[foot]
        a.plot(t, soles[:, foot], color=color, lw=1, label=("left", "right")[foot] + " sole")
        a.fill_between(t, -0.05 - 0.03 * foot, -0.03 - 0.03 * foot, where=fit.contacts.contact[:, foot],
                       color=color, alpha=0.6, lw=0)
    a.axhline(0.0, color="gray", lw=0.5)
    a.set(xlabel="t [s]", ylabel="z [m]", title="heights (bars: contact)")
    a.legend(fontsize=8)
    a = ax[1, 0]
    px = fit.camera.project(fit.grounding.to_camera(clip.joints))
    ks = list(DIRECT_JOINTS)
    err = np.linalg.norm(px[:, ks] - tr.image_xy[:, [DIRECT_JOINTS[k] for k in ks]], axis=-1)
    a.plot(t, np.nanmean(np.where(tr.detected[:, None], err, np.nan), axis=1), color="tab:red",
           label="reprojection [px]")
    a.set(xlabel="t [s]", ylabel="px", title="fitted joints vs detected landmarks")
    b = a.twinx()
    b.plot(t, clip.confidence.mean(axis=1), color="tab:green", lw=1, label="mean confidence")
    b.set_ylim(0, 1.05)
    a.legend(loc="upper left", fontsize=8)
    b.legend(loc="upper right", fontsize=8)
    a = ax[1, 1]
    acc_fit = np.linalg.norm(finite_difference(clip.joints, clip.fps, 2), axis=-1).mean(axis=0)
    raw = fit.landmark_joints  # hip-centred, camera axes: its jitter has no root motion in it
    acc_raw = np.nanmean(np.linalg.norm(finite_difference(raw, clip.fps, 2), axis=-1), axis=0)
    x = np.arange(smpl.NUM_JOINTS)
    a.bar(x - 0.2, acc_raw, 0.4, label="landmarks (hip-centred, raw)", color="lightgray")
    a.bar(x + 0.2, acc_fit, 0.4, label="fitted clip (world)", color="tab:purple")
    a.set_xticks(x, [n.replace("left_", "L ").replace("right_", "R ") for n in smpl.JOINT_NAMES], rotation=90,
                 fontsize=7)
    a.set(ylabel="mean |acceleration| [m/s^2]", title="jitter")
    a.legend(fontsize=8)
    fig.suptitle(title or clip.source)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
