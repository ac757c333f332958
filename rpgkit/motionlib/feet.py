"""Reference feasibility: remove foot skating from a G1 clip by re-solving the legs.

Retargeted clips often slide a foot over the floor while it carries weight (PBHC Hooks_punch: 0.7 m per
foot), which a tracking policy cannot reproduce: the real foot sticks, the reference walks away. Here a
foot is in contact while its ankle-roll link is near the clip's ground level and moves slowly; a slow
slide longer than ``drift`` becomes a sequence of short steps (one foot at a time). Within a contact
run the foot is pinned flat (ankle xy and yaw: the run's median; height: the clip's ground level, which
:func:`rpgkit.motionlib.ground.grounded` later puts on the floor). Between runs the ankle travels from
the lift-off spot to the touch-down spot on a minimum-jerk path with a lift arc, keeping the clip's own
excursion off that chord (a kick still kicks). Then only the 12 leg joints are re-solved per frame
(damped Gauss-Newton on the MuJoCo model with the joint limits as bounds, warm-started from the clip's
angles) in two passes: first the flattest stance foot the limits allow, then every frame against
those stance poses and the swing paths. The root and every other joint stay bit-identical.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np
from scipy.optimize import lsq_linear
from scipy.spatial.transform import Rotation

from rpgkit.errors import RpgkitError
from rpgkit.motionlib.ground import ground_level
from rpgkit.motionlib.manifest import FEET_MODES
from rpgkit.motionlib.schema import RobotMotion, reorder_joints

SIDES = ("left", "right")
# IK error weights (x, y, z, rotation): pass 1 holds the stance foot's position and lets flatness give
# way (a soft height would sink the foot into the floor); in pass 2 a swing foot's orientation gives way.
STANCE_FIRST = np.tile([1.0, 1.0, 1.0, 0.01, 0.01, 0.01], (2, 1))
SWING_WEIGHTS = np.array([1.0, 1.0, 1.0, 0.02, 0.02, 0.02])
LEG_JOINTS = tuple(
    tuple(f"{s}_{j}_joint" for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"))
    for s in SIDES
)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where a boolean (T,) mask is True."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def clean_mask(mask: np.ndarray, min_frames: int) -> np.ndarray:
    """Fill False gaps and drop True runs shorter than ``min_frames`` (gaps first; edges kept)."""
    out = mask.astype(bool).copy()
    T = out.size
    for a, b in runs(~out):
        if 0 < a and b < T and b - a < min_frames:
            out[a:b] = True
    for a, b in runs(out):
        if b - a < min_frames:
            out[a:b] = False
    return out


@dataclass(frozen=True)
class FootCleanConfig:
    """Contact detection, swing shape and leg IK settings (metres, seconds, radians)."""

    height: float = 0.03  # contact: ankle at most this far above the clip's ground level
    speed: float = 0.45  # contact: horizontal ankle speed below this [m/s] ...
    rise: float = 0.15  # ... and vertical speed below this [m/s] (a foot lifting off is not standing)
    min_contact_s: float = 0.1  # shorter contact runs (and gaps) are dropped (filled)
    drift: float = 0.06  # a contact run whose foot drifts farther than this [m] (or turns more than
    drift_yaw: float = 0.35  # this [rad]) from where it landed is split by a step ...
    step_s: float = 0.2  # ... of this duration [s] (the robot cannot stay put while the pelvis moves away)
    lift_per_m: float = 0.25  # swing arc height per metre of step ...
    lift_min: float = 0.05  # ... clamped to [lift_min, lift_max] above the flat-foot height (5 cm: a step
    # clears the 3 cm band the skate measure of the brief counts as "on the floor")
    lift_max: float = 0.08
    ik_iters: int = 50
    ik_damping: float = 1e-3
    ik_tol_pos: float = 1e-5  # [m]
    ik_tol_rot: float = 1e-4  # [rad]

    def __post_init__(self) -> None:
        for name in ("height", "speed", "rise", "min_contact_s", "drift", "drift_yaw", "step_s", "lift_min", "lift_max",
                     "ik_damping", "ik_tol_pos",
                     "ik_tol_rot"):
            if not getattr(self, name) > 0:
                raise RpgkitError(f"FootCleanConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.lift_per_m < 0 or self.lift_max < self.lift_min or self.ik_iters < 1:
            raise RpgkitError("FootCleanConfig: need lift_per_m >= 0, lift_max >= lift_min, ik_iters >= 1")


# -- small rotation helpers (matrices; world frame) ------------------------------------------------

def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _log(R: np.ndarray) -> np.ndarray:
    """Rotation vector(s) of 3x3 rotation matrices (..., 3, 3)."""
    R = np.asarray(R)
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(R.shape[:-1])


def _min_jerk(u: np.ndarray) -> np.ndarray:
    return u**3 * (10 - 15 * u + 6 * u**2)


# -- kinematics --------------------------------------------------------------------------------

class _Legs:
    """The robot's MuJoCo model with the addresses of the feet and leg joints."""

    def __init__(self, variant: str) -> None:
        from rpgkit.robot import load_robot

        self.robot = load_robot(variant)
        self.model = self.robot.mj_model
        self.data = mujoco.MjData(self.model)
        idx = self.robot.mj_indices()
        self.qpos_adr = idx.qpos
        self.dof_adr = idx.qvel
        self.foot_body = idx.foot_body
        names = self.robot.joint_names
        self.leg = [np.array([names.index(n) for n in leg]) for leg in LEG_JOINTS]  # policy-order columns
        self.lower, self.upper = self.robot.joint_lower, self.robot.joint_upper
        self._jp = np.zeros((3, self.model.nv))
        self._jr = np.zeros((3, self.model.nv))

    def set(self, root_pos: np.ndarray, root_quat: np.ndarray, q: np.ndarray) -> None:
        d = self.data
        d.qpos[:3] = root_pos
        d.qpos[3:7] = root_quat / np.linalg.norm(root_quat)
        d.qpos[self.qpos_adr] = q
        mujoco.mj_kinematics(self.model, d)

    def foot_poses(self, root_pos: np.ndarray, root_quat: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T, 2, 3) ankle-roll link positions and (T, 2, 3, 3) orientations."""
        T = q.shape[0]
        pos, rot = np.empty((T, 2, 3)), np.empty((T, 2, 3, 3))
        for t in range(T):
            self.set(root_pos[t], root_quat[t], q[t])
            pos[t] = self.data.xpos[self.foot_body]
            rot[t] = self.data.xmat[self.foot_body].reshape(2, 3, 3)
        return pos, rot

    def solve(self, root_pos, root_quat, q0, tgt_p, tgt_R, cfg: FootCleanConfig,
              weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Leg angles of one frame reaching the foot targets; returns q and each foot's errors (m, rad).

        ``weights`` (2, 6): per foot, the weight of the x, y, z and rotation errors; low weights let
        those errors give way first where the joint limits forbid reaching everything.
        """
        m, d = self.model, self.data
        q = q0.copy()
        lam2 = cfg.ik_damping**2
        W = np.ones((2, 6)) if weights is None else weights
        prev_cost = np.inf
        for it in range(cfg.ik_iters + 1):
            self.set(root_pos, root_quat, q)
            errs = []
            for i in range(2):
                b = self.foot_body[i]
                ep = tgt_p[i] - d.xpos[b]
                er = _log(tgt_R[i] @ d.xmat[b].reshape(3, 3).T)
                errs.append((ep, er))
            ep = np.array([np.linalg.norm(e[0]) for e in errs])
            er = np.array([np.linalg.norm(e[1]) for e in errs])
            cost = sum(float(np.sum((W[i] * np.concatenate(errs[i])) ** 2)) for i in range(2))
            # done: within tolerance, or no longer improving (a target the limits keep out of reach)
            if (ep.max() < cfg.ik_tol_pos and er.max() < cfg.ik_tol_rot) or it == cfg.ik_iters or (
                    it and cost > prev_cost * (1 - 1e-4)):
                break
            prev_cost = cost
            mujoco.mj_comPos(m, d)  # mj_jac reads cdof/subtree_com
            for i in range(2):
                cols = self.dof_adr[self.leg[i]]
                mujoco.mj_jacBody(m, d, self._jp, self._jr, self.foot_body[i])
                J = W[i, :, None] * np.vstack([self._jp[:, cols], self._jr[:, cols]])
                e = W[i] * np.concatenate(errs[i])
                li = self.leg[i]
                # Damped Gauss-Newton step with the joint limits as bounds (a clipped step stalls on a limit).
                A = np.vstack([J, np.sqrt(lam2) * np.eye(6)])
                rhs = np.concatenate([e, np.zeros(6)])
                lo, up = self.lower[li] - q[li], self.upper[li] - q[li]
                dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), e)
                if np.any(dq < lo) or np.any(dq > up):  # the bounded solve only where a limit is in the way
                    dq = lsq_linear(A, rhs, bounds=(np.minimum(lo, 0), np.maximum(up, 0)), method="bvls").x
                dq *= min(1.0, 0.3 / max(np.abs(dq).max(), 1e-12))  # small steps: no flips to a far branch
                q[li] = np.clip(q[li] + dq, self.lower[li], self.upper[li])
        return q, ep, er


# -- targets -----------------------------------------------------------------------------------

def detect_foot_contacts(pos: np.ndarray, fps: float, ground: float, cfg: FootCleanConfig) -> np.ndarray:
    """(T, 2) booleans: ankle within ``cfg.height`` of ``ground``, slower than ``cfg.speed`` (horizontal) and
    ``cfg.rise`` (vertical)."""
    min_frames = max(2, int(round(cfg.min_contact_s * fps)))
    out = []
    for i in range(2):
        low = pos[:, i, 2] - ground < cfg.height
        v = np.gradient(pos[:, i], axis=0) * fps
        slow = (np.linalg.norm(v[:, :2], axis=1) < cfg.speed) & (np.abs(v[:, 2]) < cfg.rise)
        out.append(clean_mask(low & slow, min_frames))
    return np.stack(out, axis=1)


def split_drifting_runs(contact: np.ndarray, pos: np.ndarray, rot: np.ndarray, fps: float,
                        cfg: FootCleanConfig) -> np.ndarray:
    """``contact`` (T, 2) with a step (a ``cfg.step_s`` gap) wherever a slowly sliding foot drifts too far.

    A foot pinned for a whole slow slide would end up out of the leg's reach while the root follows the
    clip, so a run is closed once its foot is ``cfg.drift`` [m] or ``cfg.drift_yaw`` [rad] away from the
    run's first frame, and the next run starts after the step (delayed until the other foot stands).
    """
    out = contact.copy()
    half = max(1, int(round(cfg.step_s * fps / 2)))
    min_frames = max(2, int(round(cfg.min_contact_s * fps)))
    for i in range(2):
        yaw = np.unwrap(_yaw(rot[:, i]))
        for a, b in runs(contact[:, i]):
            s = a
            for t in range(a, b):
                far = np.linalg.norm(pos[t, i, :2] - pos[s, i, :2]) > cfg.drift or abs(yaw[t] - yaw[s]) > cfg.drift_yaw
                fits = t - half - s >= min_frames and b - (t + half) >= min_frames
                # one foot steps at a time: the other one stands throughout (else the step is a hop)
                if far and fits and out[t - half:t + half, 1 - i].all():
                    out[t - half:t + half, i] = False
                    s = t + half
    return out


def _yaw(R: np.ndarray) -> np.ndarray:
    """Heading of the foot's x axis, (…, 3, 3) -> (…,)."""
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def foot_targets(pos: np.ndarray, rot: np.ndarray, contact: np.ndarray, ground: float,
                 cfg: FootCleanConfig, stance_rot: np.ndarray | None = None,
                 stance_z: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pinned stance and re-shaped swing targets (T, 2, 3) and (T, 2, 3, 3) for both ankle-roll links.

    ``stance_rot`` (T, 2, 3, 3) and ``stance_z`` (T, 2), where given, replace the flat orientation and the
    ground height in contact frames (what the joint limits allow); swings then blend between those.
    """
    T = pos.shape[0]
    tp, tR = pos.copy(), rot.copy()
    for i in range(2):
        rr = runs(contact[:, i])
        if not rr:
            continue
        pins = []
        for a, b in rr:
            yaw = _yaw(rot[a:b, i])
            yaw = yaw[0] + np.median(np.angle(np.exp(1j * (yaw - yaw[0]))))  # median without the wrap
            p = np.array([*np.median(pos[a:b, i, :2], axis=0), ground])
            tp[a:b, i], tR[a:b, i] = p, _rz(yaw) if stance_rot is None else stance_rot[a:b, i]
            if stance_z is not None:
                tp[a:b, i, 2] = stance_z[a:b, i]
            pins.append((a, b))
        # Swings between runs: min-jerk chord + the clip's own excursion off its chord. Before the first and
        # after the last run the clip's first/last frame stands in for the missing pin (a clip cut in mid
        # slide then steps off instead of sliding on); those get no minimum lift (they can be 1-2 frames).
        swings = [(b1 - 1, a2, cfg.lift_min) for (_, b1), (a2, _) in zip(rr[:-1], rr[1:], strict=True)]
        if rr[0][0] > 1:
            swings.append((0, rr[0][0], 0.0))
        if rr[-1][1] < T - 1:
            swings.append((rr[-1][1] - 1, T - 1, 0.0))
        for lo, td, lift_min in swings:
            p1, p2, R1, R2 = tp[lo, i].copy(), tp[td, i].copy(), tR[lo, i].copy(), tR[td, i].copy()
            t = np.arange(lo + 1, td)
            u = (t - lo) / (td - lo)
            s = _min_jerk(u)[:, None]
            chord_o = pos[lo, i] + (pos[td, i] - pos[lo, i]) * s
            dev = pos[t, i] - chord_o
            tp[t, i, :2] = p1[:2] + (p2[:2] - p1[:2]) * s + dev[:, :2]
            lift = np.clip(cfg.lift_per_m * np.linalg.norm(p2[:2] - p1[:2]), lift_min, cfg.lift_max)
            bump = 16 * u**2 * (1 - u) ** 2
            # The clip's own lift over the floor, faded to the pinned ends (mid-swing: never below the clip).
            base = p1[2] + (p2[2] - p1[2]) * s[:, 0]  # the pinned heights at lift-off and touch-down
            own = dev[:, 2] + (chord_o[:, 2] - base) * bump
            tp[t, i, 2] = base + np.maximum(lift * bump, own)
            # Orientation: the clip's own swing orientation, its correction interpolated from the lift-off
            # to the touch-down pin (a plain slerp between the pins would flatten a kicking foot).
            C1, C2 = R1 @ rot[lo, i].T, R2 @ rot[td, i].T
            w = _log(C1.T @ C2)
            tR[t, i] = C1 @ Rotation.from_rotvec(w * s[:, :1]).as_matrix() @ rot[t, i]
    return tp, tR


# -- metrics -----------------------------------------------------------------------------------

def contact_skate(pos: np.ndarray, contact: np.ndarray) -> list[float]:
    """Horizontal travel [m] of each foot between consecutive frames that are both in contact."""
    out = []
    for i in range(2):
        both = contact[1:, i] & contact[:-1, i]
        step = np.linalg.norm(np.diff(pos[:, i, :2], axis=0), axis=1)
        out.append(float(step[both].sum()))
    return out


def low_skate(pos: np.ndarray, band: float = 0.03) -> list[float]:
    """Horizontal travel [m] of each foot while within ``band`` of its own lowest height (the brief's metric)."""
    out = []
    for i in range(2):
        low = pos[:, i, 2] < pos[:, i, 2].min() + band
        both = low[1:] & low[:-1]
        step = np.linalg.norm(np.diff(pos[:, i, :2], axis=0), axis=1)
        out.append(float(step[both].sum()))
    return out


def _max(x: np.ndarray) -> float:
    return float(x.max()) if x.size else 0.0


def _peak_speed(q: np.ndarray, fps: float, names: tuple[str, ...]) -> dict:
    v = np.abs(np.diff(q, axis=0)) * fps
    j = int(np.argmax(v.max(axis=0)))
    return {"rad_s": float(v.max()), "joint": names[j]}


# -- entry point -------------------------------------------------------------------------------

def clean_feet(m: RobotMotion, cfg: FootCleanConfig | None = None) -> tuple[RobotMotion, dict]:
    """``m`` with stance feet pinned and swings re-shaped (legs re-solved), and a report dict.

    Only the 12 leg joints change; the root and the other joints are copied bit for bit. Body poses are
    recomputed when ``m`` carries them, and ``contact`` becomes the detected contact mask.
    """
    cfg = cfg or FootCleanConfig()
    legs = _Legs(m.robot)
    names = legs.robot.joint_names
    q_in = reorder_joints(m.joint_pos, m.joint_names, names, m.source or "<motion>")
    pos, rot = legs.foot_poses(m.root_pos, m.root_quat, q_in)
    ground = ground_level(pos[:, :, 2])
    contact = split_drifting_runs(detect_foot_contacts(pos, m.fps, ground, cfg), pos, rot, m.fps, cfg)
    tp, tR = foot_targets(pos, rot, contact, ground, cfg)

    # Pass 1, stance frames: the pinned flat foot as far as the limits allow. A wide stance can need
    # more ankle roll than the G1's +-15 deg (or a longer leg than it has for the clip's pelvis height);
    # then flatness gives way first. The reached poses are the stance targets of pass 2.
    stance = np.flatnonzero(contact.any(axis=1))
    q_start = q_in.copy()
    reach_p, reach_R = pos.copy(), rot.copy()
    for t in stance:
        q1, _, _ = legs.solve(m.root_pos[t], m.root_quat[t], q_in[t], tp[t], tR[t], cfg, STANCE_FIRST)
        for i in np.flatnonzero(contact[t]):  # a swing leg starts pass 2 from the clip's angles
            q_start[t, legs.leg[i]] = q1[legs.leg[i]]
        legs.set(m.root_pos[t], m.root_quat[t], q_start[t])
        reach_p[t] = legs.data.xpos[legs.foot_body]
        reach_R[t] = legs.data.xmat[legs.foot_body].reshape(2, 3, 3)
    flat_p, flat_R = tp.copy(), tR.copy()
    tp, tR = foot_targets(pos, rot, contact, ground, cfg, stance_rot=reach_R, stance_z=reach_p[:, :, 2])

    q = q_in.copy()
    res_p = np.zeros((m.num_frames, 2))
    res_r = np.zeros((m.num_frames, 2))
    for t in range(m.num_frames):
        # a swing foot's orientation gives way to its path where the limits forbid both
        w = np.where(contact[t][:, None], 1.0, SWING_WEIGHTS)
        q[t], res_p[t], res_r[t] = legs.solve(m.root_pos[t], m.root_quat[t], q_start[t], tp[t], tR[t], cfg, w)
        if t and (res_p[t].max() > 1e-3 or res_r[t].max() > 1e-2):  # stuck on a limit: retry from the last frame
            prev = q_in[t].copy()
            prev[legs.leg[0]], prev[legs.leg[1]] = q[t - 1, legs.leg[0]], q[t - 1, legs.leg[1]]
            alt = legs.solve(m.root_pos[t], m.root_quat[t], prev, tp[t], tR[t], cfg, w)
            if (alt[1] + 0.1 * alt[2]).sum() < (res_p[t] + 0.1 * res_r[t]).sum():
                q[t], res_p[t], res_r[t] = alt

    joint_pos = m.joint_pos.copy()  # non-leg columns stay the input's bits
    for leg in LEG_JOINTS:
        for n in leg:
            joint_pos[:, m.joint_names.index(n)] = q[:, names.index(n)]
    out = replace(m, joint_pos=joint_pos, contact=contact.astype(np.float64),
                  meta={**m.meta, "feet": "clean"})
    if m.body_pos_w is not None:
        out = out.with_bodies()

    pos2, rot2 = legs.foot_poses(m.root_pos, m.root_quat, q)
    tilt_in = np.degrees(np.arccos(np.clip(rot[:, :, 2, 2], -1, 1)))
    tilt_out = np.degrees(np.arccos(np.clip(rot2[:, :, 2, 2], -1, 1)))
    off_flat = np.degrees(np.linalg.norm(_log(flat_R @ np.swapaxes(rot2, -1, -2)), axis=-1))
    swings = [max(0, len(runs(contact[:, i])) - 1) for i in range(2)]
    leg_cols = np.concatenate(legs.leg)
    leg_names = tuple(names[j] for j in leg_cols)
    report = {
        "frames": m.num_frames, "fps": m.fps, "ground_level_m": ground, "config": cfg.__dict__.copy(),
        "feet": {
            side: {
                "contact_runs": len(runs(contact[:, i])), "swings": swings[i],
                "contact_share": float(contact[:, i].mean()),
                "skate_contact_m": {"before": contact_skate(pos, contact)[i], "after": contact_skate(pos2, contact)[i]},
                "skate_low_m": {"before": low_skate(pos)[i], "after": low_skate(pos2)[i]},
                # sole tilt from horizontal in contact frames, and how far the stance foot stays from the
                # flat pin because of the joint limits
                "contact_tilt_deg_max": {"before": _max(tilt_in[contact[:, i], i]),
                                         "after": _max(tilt_out[contact[:, i], i])},
                "contact_off_flat_deg_max": _max(off_flat[contact[:, i], i]),
                "contact_above_ground_mm_max": _max(1e3 * (pos2[contact[:, i], i, 2] - ground)),
                "contact_below_ground_mm_max": _max(1e3 * (ground - pos2[contact[:, i], i, 2])),
                "contact_xy_off_pin_mm_max": _max(1e3 * np.linalg.norm(pos2[:, i, :2] - flat_p[:, i, :2],
                                                                        axis=1)[contact[:, i]]),
            }
            for i, side in enumerate(SIDES)
        },
        # worst IK miss against the final targets, over all feet and frames, feet in contact, feet in swing
        "ik_residual": {
            k: {"pos_mm": _max(res_p[sel] * 1e3), "rot_deg": _max(np.degrees(res_r[sel]))}
            for k, sel in (("all", np.ones_like(contact)), ("contact", contact), ("swing", ~contact))
        },
        "leg_change_rad": float(np.abs(q - q_in).max()),
        "peak_joint_speed": {"before": _peak_speed(q_in, m.fps, names), "after": _peak_speed(q, m.fps, names)},
        "peak_leg_joint_speed": {"before": _peak_speed(q_in[:, leg_cols], m.fps, leg_names),
                                 "after": _peak_speed(q[:, leg_cols], m.fps, leg_names)},
    }
    return out, report


def check_feet_mode(mode: str, where: object = "<motion>", field: str = "feet") -> None:
    """Refuse a ``feet:`` value other than :data:`FEET_MODES`, naming the file and field."""
    from rpgkit.errors import MotionFormatError

    if mode not in FEET_MODES:
        raise MotionFormatError(where, field, f"unknown value {mode!r}; valid: {list(FEET_MODES)}")


def apply_feet_mode(m: RobotMotion, mode: str, where: object = "<motion>", field: str = "feet") -> RobotMotion:
    """``m`` as the manifest's ``feet:`` option asks (``raw``: unchanged, ``clean``: :func:`clean_feet`)."""
    check_feet_mode(mode, where, field)
    return m if mode == "raw" else clean_feet(m)[0]


__all__ = ["FEET_MODES", "FootCleanConfig", "apply_feet_mode", "check_feet_mode", "clean_feet", "clean_mask",
           "contact_skate", "detect_foot_contacts", "foot_targets", "low_skate", "runs", "split_drifting_runs"]
