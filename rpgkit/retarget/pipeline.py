"""Human clip -> G1 robot motion: smoothing, scaling, contacts, IK, output. One function per step."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.signal import butter, filtfilt

from rpgkit.human.clip import HumanClip
from rpgkit.motionlib.schema import RobotMotion
from rpgkit.retarget.config import RetargetConfig
from rpgkit.retarget.contacts import detect_contacts, foot_rest_pitch, pin_stance_feet
from rpgkit.retarget.correspondence import G1Proportions, Targets, build_targets
from rpgkit.retarget.ik import G1FrameIK


@dataclass(frozen=True)
class RetargetResult:
    """A retargeted motion with what the quality report needs."""

    motion: RobotMotion
    targets: Targets  # scaled human targets (stance-pinned) the IK tracked
    human_contact: np.ndarray  # (T, 2) bool
    seconds: float  # wall time of the IK (and target building)
    report: dict
    cpu_seconds: float = 0.0  # CPU time of this process for the same work (robust to machine load)


def smooth(joints: np.ndarray, fps: float, cutoff_hz: float) -> np.ndarray:
    """Zero-lag low-pass: 2nd-order Butterworth run forwards and backwards along time (axis 0)."""
    if cutoff_hz <= 0 or cutoff_hz >= 0.5 * fps or joints.shape[0] < 10:
        return joints
    b, a = butter(2, cutoff_hz / (0.5 * fps))
    return filtfilt(b, a, joints, axis=0, padlen=min(3 * max(len(a), len(b)), joints.shape[0] - 1))


def human_joint_dict(clip: HumanClip, cutoff_hz: float) -> dict[str, np.ndarray]:
    j = smooth(clip.joints, clip.fps, cutoff_hz)
    return {n: j[:, i] for i, n in enumerate(clip.joint_names)}


def prepare_targets(clip: HumanClip, cfg: RetargetConfig, g1p: G1Proportions) -> tuple[Targets, np.ndarray]:
    """Scaled, stance-pinned G1 targets and the human contact labels (T, 2)."""
    joints = human_joint_dict(clip, cfg.smoothing_hz)
    contact = detect_contacts(joints, clip.fps, cfg.contact_height, cfg.contact_speed, cfg.contact_min_frames)
    tg = build_targets(joints, g1p, foot_rest_pitch(joints, contact))
    pos = pin_stance_feet(tg.pos, contact, g1p)
    return replace(tg, pos=pos), contact


def stance_weights(contact: np.ndarray, ramp: int) -> np.ndarray:
    """(T, 2) weights of the sole-flat task: 1 inside contact runs, ramping up over the first ``ramp``
    frames of a run and down over its last ones (no snap of the ankle at touch-down and lift-off)."""
    from rpgkit.retarget.contacts import runs

    out = np.zeros(contact.shape)
    for i in range(contact.shape[1]):
        for a, b in runs(contact[:, i]):
            k = np.arange(b - a)
            out[a:b, i] = np.minimum(1.0, np.minimum(k + 1, b - a - k) / max(ramp, 1))
    return out


_SOLVERS: dict = {}


def _solver(cfg: RetargetConfig):
    """One IK object per config and process (the compiled model is reused across clips); a few kept."""
    key = repr(cfg)
    if key not in _SOLVERS:
        if len(_SOLVERS) >= 4:
            _SOLVERS.pop(next(iter(_SOLVERS)))
        if cfg.solver == "mink":
            from rpgkit.retarget.ik_mink import MinkFrameIK

            _SOLVERS[key] = MinkFrameIK(cfg)
        else:
            _SOLVERS[key] = G1FrameIK(cfg)
    ik = _SOLVERS[key]
    ik.qp_solves = ik.iterations = 0
    return ik


def retarget_clip(clip: HumanClip, cfg: RetargetConfig | None = None, skill: str = "",
                  progress=None) -> RetargetResult:
    """Retarget one human clip to the G1.

    Args:
        clip: z-up, metre human motion (:func:`rpgkit.human.read_human_motion`).
        cfg: settings; default :class:`RetargetConfig`.
        skill: skill label stored in the motion.
        progress: optional callable ``progress(frames_done, total)``.
    """
    from rpgkit.retarget.metrics import quality_report

    cfg = cfg or RetargetConfig()
    ik = _solver(cfg)  # built once per process and config (model compile): not part of fps_processed
    t0, c0 = time.perf_counter(), time.process_time()
    g1p = G1Proportions.of(ik.model)
    tg, contact = prepare_targets(clip, cfg, g1p)
    T = clip.num_frames
    dt = 1.0 / clip.fps
    qpos = np.empty((T, ik.model.nq))
    ik.reset(tg.pos[0, 0], tg.pelvis_rot[0])
    q_prev = None
    flat = stance_weights(contact, cfg.contact_ramp_frames)
    for t in range(T):
        qpos[t] = ik.solve(tg.pos[t], tg.pelvis_rot[t], tg.torso_rot[t], flat[t], q_prev, dt,
                           cfg.iters_first if t == 0 else cfg.iters)
        q_prev = qpos[t, ik.qpos_idx]
        if progress is not None and (t % 50 == 0 or t == T - 1):
            progress(t + 1, T)
    seconds, cpu_seconds = time.perf_counter() - t0, time.process_time() - c0
    quat = qpos[:, 3:7] / np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
    motion = RobotMotion(
        fps=float(clip.fps), robot=cfg.robot, joint_names=ik.robot.joint_names,
        joint_pos=qpos[:, ik.qpos_idx], root_pos=qpos[:, :3].copy(), root_quat=quat,
        contact=contact.astype(np.float64), skill=skill, source=f"rpgkit retarget: {clip.source}",
        meta={"ik_iterations": ik.iterations, "qp_solves": ik.qp_solves, "root_scale": tg.root_scale},
    ).with_bodies()
    report = quality_report(motion, targets=tg, contact=contact, seconds=seconds)
    return RetargetResult(motion=motion, targets=tg, human_contact=contact, seconds=seconds, report=report,
                          cpu_seconds=cpu_seconds)


def skill_from_path(path: str | Path) -> str:
    """A skill label from a file name: the first known fighting/locomotion word, else the stem."""
    stem = Path(path).stem.lower()
    for word in ("kick", "punch", "slash", "jump", "dance", "dash", "run", "walk", "celebrat", "cr7"):
        if word in stem:
            return {"celebrat": "celebrate", "cr7": "celebrate"}.get(word, word)
    return Path(path).stem
