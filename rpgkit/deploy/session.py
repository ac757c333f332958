"""Building a deploy session from files: skills (gated bundle, expert run, manifest), locomotion, command
source; plus the report plot. The ``rpgkit deploy`` commands are thin wrappers around these."""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from rpgkit.assets import STAND_CLIP, STAND_POLICY, asset
from rpgkit.atomic import atomic_path, write_text_atomic
from rpgkit.deploy import commands as C
from rpgkit.deploy.driver import SessionReport
from rpgkit.deploy.pipeline import SkillEntry, SkillLibrary
from rpgkit.errors import RpgkitError, UnknownNameError
from rpgkit.policy.checkpoint import folder_checkpoint
from rpgkit.policy.locomotion import load_locomotion
from rpgkit.policy.tracking_policy import load_tracking_policy
from rpgkit.tracking.reference import ReferenceClip


def load_skill_library(spec: str | os.PathLike, motions: str | os.PathLike | None = None,
                       only: Sequence[str] | None = None) -> SkillLibrary:
    """Skills from a gated bundle / gating run folder (one policy, ``c_t`` per skill), an expert run
    folder (one expert per skill; ``motions`` or the run's stored ``motions``) or a YAML manifest
    ``{skills: [{name, motion, policy}]}``. ``only`` keeps these skills (an expert run then loads just
    their experts, so the other skills' clips need not be on the machine)."""
    return _select(_load_skill_library(spec, motions, only), only)


def _select(library: SkillLibrary, only: Sequence[str] | None) -> SkillLibrary:
    if not only:
        return library
    return SkillLibrary(tuple(library.get(name) for name in only))  # get() lists the valid names


def _load_skill_library(spec, motions, only) -> SkillLibrary:
    path = Path(spec)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return SkillLibrary.from_manifest(path)
    if path.is_dir() and (path / "experts").is_dir() and folder_checkpoint(path / "gating") is None:
        experts = sorted(p for p in (path / "experts").iterdir() if folder_checkpoint(p) is not None)
        if not experts:
            raise RpgkitError(f"{path}/experts: no <skill>/latest.pt or policy.pt checkpoints")
        if only:
            unknown = [s for s in only if s not in {d.name for d in experts}]
            if unknown:
                raise UnknownNameError("skill", unknown[0], tuple(d.name for d in experts))
            experts = [d for d in experts if d.name in only]
        entries = []
        for d in experts:
            tp = load_tracking_policy(folder_checkpoint(d), motions=motions, ground_motions=True)
            m = tp.lib.motions[tp.motion_of_skill[0]]
            entries.append(SkillEntry(tp.skills[0], tp, 0, ReferenceClip(m, name=tp.skills[0])))
        return SkillLibrary(tuple(entries))
    if path.is_file() or path.is_dir():
        tp = load_tracking_policy(path, motions=motions, ground_motions=True)
        clips = [ReferenceClip(tp.lib.motions[tp.motion_of_skill[i]], name=s) for i, s in enumerate(tp.skills)]
        return SkillLibrary.from_gated(tp, tp.skills, clips)
    raise RpgkitError(
        f"--policy {spec}: not found; expected a gated bundle (.pt), a gating or expert run folder, "
        "or a skills manifest (.yaml)"
    )


class StandLocomotion:
    """A trained stand expert in the locomotion slot: tracks a standing clip (looped), ignores velocity.

    Walking needs a velocity policy (e.g. ASAP's ``dec_loco_g1_29dof.onnx``); this keeps the pipeline
    runnable with the project's own files.
    """

    def __init__(self, tracking_policy) -> None:
        self.policy = tracking_policy
        self.name = f"stand({tracking_policy.name})"
        self.control = tracking_policy.control
        self._t = 0.0
        self._period = tracking_policy.clip_duration(0) - 2 * tracking_policy.control.control_dt

    def reset(self) -> None:
        self.policy.reset()
        self._t = 0.0

    def set_command(self, lin_vel, yaw_rate) -> None:
        del lin_vel, yaw_rate  # standing only

    def act(self, inp):
        out = self.policy.act(replace(inp, time=self._t % self._period, skill=0))
        self._t += self.control.control_dt
        return out


def load_locomotion_slot(spec: str, robot=None):
    """``stand`` (the shipped rpgkit stand policy), an rpgkit stand-expert checkpoint, an rpgkit locomotion
    ONNX, or ASAP's ``dec_loco`` ONNX."""
    path = Path(spec)
    if spec != "stand" and path.suffix != ".pt" and not path.is_dir():
        return load_locomotion(spec, robot)
    with asset(STAND_CLIP) as clip, contextlib.ExitStack() as stack:
        ck = stack.enter_context(asset(STAND_POLICY)) if spec == "stand" else path
        if not ck.is_file():
            raise RpgkitError(
                f"the shipped stand policy {ck} is missing; train one with "
                "`rpgkit train experts --motions rpgkit/assets/stand.npz --baseline` or pass --locomotion PATH"
            )
        return StandLocomotion(load_tracking_policy(ck, motions=clip))


def command_source(script: str | None, keyboard: bool, gamepad: str | None, skills: tuple[str, ...]):
    chosen = [x for x in (script, keyboard or None, gamepad) if x]
    if len(chosen) != 1:
        raise RpgkitError("choose exactly one command source: --script FILE, --keyboard or --gamepad [DEVICE]")
    if script:
        tl = C.ScriptedTimeline.load(script)
        tl.check_skills(skills)
        return tl
    if keyboard:
        return C.TerminalKeyboard(C.KeyboardMapper(skills))
    return C.LinuxJoystick(C.GamepadMapper(skills), device=None if gamepad == "auto" else gamepad)


def write_report(report: SessionReport, json_path: str | os.PathLike | None, plot_path: str | os.PathLike | None):
    if json_path:
        write_text_atomic(json_path, json.dumps(report.summary(), indent=2))
    if plot_path:
        plot_session(report, plot_path)


def plot_session(report: SessionReport, path: str | os.PathLike, title: str = "") -> Path:
    """Mode/skill timeline, and the gate's upper/lower weights when a gate drove the skills (Fig. 4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = report.arrays
    t = a["time"]
    gw = a.get("gate_weights")
    rows = 3 if gw is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(10, 2.2 + 2.2 * rows), sharex=True, squeeze=False)
    ax = axes[0, 0]
    labels = [s if s else m for m, s in zip(a["mode"], a["skill"], strict=True)]
    names = list(dict.fromkeys(["locomotion", "stance", *report.skills]))
    y = np.array([names.index(x) if x in names else -1 for x in labels])
    ax.step(t, y, where="post", color="k")
    ax.set_yticks(range(len(names)), names)
    ax.set_title(title or f"pipeline session: {len(report.falls)} falls")
    for f in report.falls:
        ax.axvline(f, color="r", ls="--")
    if gw is not None:
        n = gw.shape[1] // 2
        # gate weights exist only on skill steps; show them there
        on = np.array([m == "skill" for m in a["mode"]])
        for r, (lab, off) in enumerate((("upper body", 0), ("lower body", n))):
            axr = axes[r + 1, 0]
            for m in range(n):
                w = np.where(on, gw[:, off + m], np.nan)
                axr.plot(t, w, label=report.skills[m] if m < len(report.skills) else f"expert {m}")
            axr.set_ylabel(f"{lab}\nweight")
            axr.set_ylim(-0.02, 1.02)
            axr.legend(loc="upper right", fontsize=8, ncol=n)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)
