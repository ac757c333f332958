"""Run ASAP / HumanoidVerse motion-tracking ONNX experts unchanged: their 380-value actor observation.

HumanoidVerse builds the actor observation from six per-step terms plus a 4-step history of the same
six terms, and concatenates **term names in sorted order** (``sorted(obs_config)``), also inside the
history block. Per step (76 values, after scaling):

=================  ====  =======  ==========================================
term               size  scale    value
=================  ====  =======  ==========================================
actions            23    1        last raw policy action (clipped to +-100)
base_ang_vel       3     0.25     pelvis angular velocity, pelvis frame [rad/s]
dof_pos            23    1        q - default pose [rad]
dof_vel            23    0.05     joint velocity [rad/s]
projected_gravity  3     1        gravity unit vector in the pelvis frame
ref_motion_phase   1     1        motion time / motion length (length = (T-1)/fps)
=================  ====  =======  ==========================================

Actor layout (380): ``actions, base_ang_vel, dof_pos, dof_vel, history_actor, projected_gravity,
ref_motion_phase`` where ``history_actor`` (304) is, per term in the same sorted order, the previous
4 steps of that term, **newest first** (HumanoidVerse's history handler rolls new entries in at index 0
and is updated after the observation is built, so the current step is not in its own history).
ASAP trains with gains ``asap``, default pose ``asap`` (arms 0), action scale 0.25, 50 Hz control.

The convention choices are fields of :class:`AsapObsConventions`, so each can be flipped on its own
when checking a policy (``benchmarks/eval_asap_conventions.py`` does exactly that).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rpgkit.errors import RpgkitError
from rpgkit.policy.interface import ControlSpec, PolicyInput, PolicyOutput
from rpgkit.robot import load_robot

# Per-step terms in HumanoidVerse's sorted order with their sizes (23-DOF) and scales.
ASAP_TERMS: tuple[tuple[str, int, float], ...] = (
    ("actions", 23, 1.0),
    ("base_ang_vel", 3, 0.25),
    ("dof_pos", 23, 1.0),
    ("dof_vel", 23, 0.05),
    ("projected_gravity", 3, 1.0),
    ("ref_motion_phase", 1, 1.0),
)
ASAP_HISTORY_LENGTH = 4
ASAP_OBS_DIM = sum(n for _, n, _ in ASAP_TERMS) * (1 + ASAP_HISTORY_LENGTH)  # 380


@dataclass(frozen=True)
class AsapObsConventions:
    """The choices that make or break an ASAP policy in another simulator (defaults = HumanoidVerse).

    Attributes:
        history_newest_first: history entries ordered t-1, t-2, ... (False: oldest first).
        sorted_terms: concatenate terms alphabetically (False: config order
            base_ang_vel, projected_gravity, dof_pos, dof_vel, actions, ref_motion_phase).
        phase_lead_steps: the phase describes the reference ``lead`` control steps ahead of the robot's
            clock (HumanoidVerse queries the motion at ``(episode_length + 1) * dt``, so 1).
        history_includes_current: the history block starts with the current step (False: HumanoidVerse
            adds the step to the history after building the observation).
        ang_vel_in_world: feed the pelvis angular velocity in the world frame (False: pelvis frame).
    """

    history_newest_first: bool = True
    sorted_terms: bool = True
    phase_lead_steps: int = 1
    history_includes_current: bool = False
    ang_vel_in_world: bool = False


_CONFIG_ORDER = ("base_ang_vel", "projected_gravity", "dof_pos", "dof_vel", "actions", "ref_motion_phase")


class AsapObservation:
    """Stateful builder of the 380-value actor observation (keeps the 4-step history)."""

    def __init__(self, default_joint_pos: np.ndarray, conventions: AsapObsConventions = AsapObsConventions()):
        self.default_joint_pos = np.asarray(default_joint_pos, dtype=np.float64)
        self.conventions = conventions
        terms = {name: (size, scale) for name, size, scale in ASAP_TERMS}
        order = sorted(terms) if conventions.sorted_terms else list(_CONFIG_ORDER)
        self.terms = tuple((name, *terms[name]) for name in order)
        self.reset()

    def reset(self) -> None:
        self._history = {name: np.zeros((ASAP_HISTORY_LENGTH, size)) for name, size, _ in self.terms}

    def current_terms(self, inp: PolicyInput, phase: float) -> dict[str, np.ndarray]:
        """The six scaled per-step terms."""
        ang_vel = inp.root_ang_vel_b
        if self.conventions.ang_vel_in_world:
            from scipy.spatial.transform import Rotation

            ang_vel = Rotation.from_quat(np.asarray(inp.root_quat)[[1, 2, 3, 0]]).apply(ang_vel)
        raw = {
            "actions": inp.last_action,
            "base_ang_vel": ang_vel,
            "dof_pos": inp.joint_pos - self.default_joint_pos,
            "dof_vel": inp.joint_vel,
            "projected_gravity": inp.projected_gravity,
            "ref_motion_phase": np.array([phase]),
        }
        return {name: np.asarray(raw[name], dtype=np.float64) * scale for name, _, scale in self.terms}

    def build(self, inp: PolicyInput, phase: float) -> np.ndarray:
        """The (380,) observation for this step; then this step enters the history."""
        cur = self.current_terms(inp, phase)
        if self.conventions.history_includes_current:
            self._push(cur)
        hist = []
        for name, _, _ in self.terms:
            h = self._history[name]
            hist.append((h if self.conventions.history_newest_first else h[::-1]).reshape(-1))
        blocks = {name: cur[name] for name, _, _ in self.terms}
        blocks["history_actor"] = np.concatenate(hist)
        order = sorted(blocks) if self.conventions.sorted_terms else [*_CONFIG_ORDER[:4], "history_actor",
                                                                        *_CONFIG_ORDER[4:]]
        obs = np.concatenate([blocks[k] for k in order])
        if not self.conventions.history_includes_current:
            self._push(cur)
        return obs

    def _push(self, cur: dict[str, np.ndarray]) -> None:
        for name, _, _ in self.terms:  # newest at index 0
            self._history[name] = np.concatenate([cur[name][None], self._history[name][:-1]], axis=0)


class AsapTrackingPolicy:
    """An ASAP/HumanoidVerse 23-DOF motion-tracking ONNX (``actor_obs [1,380] -> action [1,23]``).

    The expert was trained on one clip; it sees the clip only through ``ref_motion_phase``, which is
    taken from ``PolicyInput.reference.phase`` (the runner's reference clock), clipped to [0, 1].
    """

    def __init__(self, path: str | Path, conventions: AsapObsConventions = AsapObsConventions(),
                 control_dt: float = 0.02) -> None:
        import onnxruntime as ort

        path = Path(path)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        try:
            self._session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:
            raise RpgkitError(f"{path}: not a loadable ONNX model ({exc.__class__.__name__}: {exc})") from None
        inp = self._session.get_inputs()[0]
        if list(inp.shape)[-1] != ASAP_OBS_DIM:
            raise RpgkitError(
                f"{path}: input {inp.name!r} has shape {inp.shape}; an ASAP 23-DOF tracking expert takes "
                f"[1, {ASAP_OBS_DIM}] (use an rpgkit ONNX with metadata for other layouts)"
            )
        self._input_name = inp.name
        self.path = path
        self.name = path.stem
        robot = load_robot("g1_23dof", gains="asap", default_pose="asap")
        self.control = ControlSpec.of_robot(robot, control_dt=control_dt)
        self.conventions = conventions
        self.obs = AsapObservation(self.control.default_joint_pos, conventions)

    def reset(self) -> None:
        self.obs.reset()

    def act(self, inp: PolicyInput) -> PolicyOutput:
        ref = inp.reference
        if ref is None:
            raise RpgkitError(f"ASAP policy {self.name!r} needs a reference clip (its phase) to act")
        lead = self.conventions.phase_lead_steps * self.control.control_dt
        phase = (ref.time + lead) / ref.duration
        obs = self.obs.build(inp, float(np.clip(phase, 0.0, 1.0)))
        action = self._session.run(None, {self._input_name: obs[None].astype(np.float32)})[0][0].astype(np.float64)
        action = np.clip(action, -self.control.action_clip, self.control.action_clip)
        return PolicyOutput(action, self.control.joint_target(action))
