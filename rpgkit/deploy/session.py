"""Building a deploy session from files: skills (gated bundle, expert run, manifest), locomotion, command
source; plus the report plot. The ``rpgkit deploy`` commands are thin wrappers around these."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from rpgkit.deploy import commands as C
from rpgkit.deploy.bridge import BridgeMode
from rpgkit.deploy.pipeline import RobotMeasurement, SessionReport, SkillEntry, SkillLibrary
from rpgkit.errors import RpgkitError
from rpgkit.policy.checkpoint import folder_checkpoint
from rpgkit.policy.locomotion import load_locomotion
from rpgkit.policy.tracking_policy import load_tracking_policy
from rpgkit.tracking.reference import ReferenceClip


def load_skill_library(spec: str | os.PathLike, motions: str | os.PathLike | None = None) -> SkillLibrary:
    """Skills from a gated bundle / gating run folder (one policy, ``c_t`` per skill), an expert run
    folder (one expert per skill; ``motions`` or the run's stored ``motions``) or a YAML manifest
    ``{skills: [{name, motion, policy}]}``."""
    path = Path(spec)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        return SkillLibrary.from_manifest(path)
    if path.is_dir() and (path / "experts").is_dir() and folder_checkpoint(path / "gating") is None:
        experts = sorted(p for p in (path / "experts").iterdir() if folder_checkpoint(p) is not None)
        if not experts:
            raise RpgkitError(f"{path}/experts: no <skill>/latest.pt or policy.pt checkpoints")
        entries = []
        for d in experts:
            tp = load_tracking_policy(folder_checkpoint(d), motions=motions)
            m = tp.lib.motions[tp.motion_of_skill[0]]
            entries.append(SkillEntry(tp.skills[0], tp, 0, ReferenceClip(m, name=tp.skills[0])))
        return SkillLibrary(tuple(entries))
    if path.is_file() or path.is_dir():
        tp = load_tracking_policy(path, motions=motions)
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
    repo = Path(__file__).resolve().parents[2]
    if spec == "stand":
        ck = repo / "datasets" / "policies" / "stand.pt"
        if not ck.is_file():
            raise RpgkitError(
                f"the shipped stand policy {ck} is missing; train one with "
                "`rpgkit train experts --motions datasets/samples/stand.npz --baseline` "
                "or pass --locomotion PATH"
            )
        return StandLocomotion(load_tracking_policy(ck, motions=repo / "datasets" / "samples" / "stand.npz"))
    path = Path(spec)
    if path.suffix == ".pt" or path.is_dir():
        return StandLocomotion(load_tracking_policy(path, motions=repo / "datasets" / "samples" / "stand.npz"))
    return load_locomotion(spec, robot)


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
        p = Path(json_path)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_suffix(".tmp")
        tmp.write_text(json.dumps(report.summary(), indent=2))
        os.replace(tmp, p)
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
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def run_robot(
    pipeline, bridge, source, *, duration: float | None = None, substeps: int = 10, clock=None, sleep=None, on_step=None
) -> dict:
    """Drive the real (or dry-run) robot: the pipeline at its control rate, ``substeps`` bridge steps
    (safety checks + one published command each) per control step, paced by ``clock``/``sleep``.

    An e-stop command latches the bridge's e-stop; a bridge fault stops the pipeline's skills too
    (damping). Returns counts of the bridge modes seen.
    """
    import time

    clock = clock or time.monotonic
    sleep = sleep or time.sleep
    cdt = pipeline.config.control_dt
    seen: dict[str, int] = {}
    t0 = clock()
    step = 0
    try:
        while True:
            now = step * cdt
            cmd = source.poll(now)
            if cmd.quit or (duration is not None and now >= duration):
                break
            st = bridge.state()
            if cmd.estop:
                bridge.estop("e-stop command")
            if st is not None:
                z = np.zeros(3)
                meas = RobotMeasurement(
                    st.joint_pos, st.joint_vel, z, st.root_quat, z, st.root_ang_vel_b, st.projected_gravity
                )
                out = pipeline.step(now, cmd, meas)
                bridge.command(out.joint_target, out.kp, out.kd)
            for k in range(substeps):
                status = bridge.step()
                seen[status.mode.value] = seen.get(status.mode.value, 0) + 1
                wait = t0 + now + (k + 1) * cdt / substeps - clock()
                if wait > 0:
                    sleep(wait)
            if bridge.mode in (BridgeMode.DAMPING, BridgeMode.ESTOP) and pipeline.mode.value != "damping":
                pipeline.step(now, type(cmd)(estop=True), meas) if st is not None else None
            if on_step is not None:
                on_step(now, bridge.mode)
            step += 1
    finally:
        source.close()
        bridge.dds.publish_lowcmd(bridge.damping_command())  # leave the robot in damping
        bridge.dds.close()
    return seen
