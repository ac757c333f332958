"""Landmark track -> grounded SMPL clip: the fitting stage of ``rpgkit video``.

Order of work (all batched over frames):

0. Frames that cannot be the subject (the root jumps faster than ``max_root_speed`` or the stature
   changes by more than ``max_stature_change``: :mod:`rpgkit.video.plausibility`) are marked lost, and
   frames where the pose model reported the mirror image of a turning person are repaired
   (:mod:`rpgkit.video.orientation`).
1. Landmarks below ``min_visibility``, undetected and lost frames are gaps; they are filled by linear
   interpolation in time (and carry low weight in the IK).
2. The 33 landmarks become the 24 SMPL joints (:mod:`rpgkit.video.landmarks`), hip-centred, metric.
3. Bone lengths are estimated once for the clip (confidence-weighted median per bone, left/right
   averaged) on the directions of rpgkit's built-in SMPL skeleton, then scaled to ``height_m`` if given.
4. The root track in camera coordinates comes from the image (:mod:`rpgkit.video.camera`); body joints
   and root track are low-passed with a zero-lag filter (different cut-offs: depth is noisier).
5. Gravity, heading and floor from the feet (:mod:`rpgkit.video.grounding`); targets go to the world.
6. IK on the fixed skeleton (:mod:`rpgkit.video.ik`) gives ``poses (T, 72)`` and ``trans``.
7. Foot contacts pin the vertical; the joints stored are SMPL FK of the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.ndimage import median_filter

from rpgkit.human import HumanClip, smpl
from rpgkit.video.camera import PinholeCamera, solve_root_translation
from rpgkit.video.grounding import (
    FEET,
    Contacts,
    Grounding,
    estimate_grounding,
    image_contacts,
    pin_feet,
    planted_foot_targets,
)
from rpgkit.video.ik import IKResult, solve_ik
from rpgkit.video.landmarks import smpl_confidence, smpl_joints_from_landmarks
from rpgkit.video.orientation import FlipConfig, body_up, detect_flips, mirror_frames
from rpgkit.video.plausibility import IdentityCheck, check_identity, landmark_stature
from rpgkit.video.pose import LandmarkTrack
from rpgkit.video.reader import VideoError
from rpgkit.video.temporal import fill_gaps, lowpass

_J = {n: i for i, n in enumerate(smpl.JOINT_NAMES)}
GAP_WEIGHT = 0.05  # IK weight of interpolated (never seen) joint targets
MAX_WRIST_BEND_DEG = 60.0
PLANTED_WEIGHT = 4.0  # IK weight of a planted foot (others are at most 1)


@dataclass(frozen=True)
class FitConfig:
    """How a landmark track becomes an SMPL clip. Lengths in metres, frequencies in Hz."""

    height_m: float | None = None  # stature of the person; None keeps MediaPipe's metric scale
    focal_px: float | None = None  # camera focal length; None: the image diagonal (53 deg diagonal FoV)
    min_visibility: float = 0.5  # landmarks below are treated as missing and filled
    joint_cutoff_hz: float = 4.0  # zero-lag low-pass of body joints (hip-centred); kicks keep their peak
    hand_cutoff_hz: float = 3.0  # the hand joints (from finger knuckle landmarks, the noisiest)
    root_cutoff_hz: float = 3.0  # zero-lag low-pass of the root track across the image
    depth_cutoff_hz: float = 1.5  # ... and along the camera axis, where the monocular depth is noisy
    ik_iterations: int = 5  # per LM pass; the second (planted-feet) pass starts from the first
    contact_speed: float = 0.3  # m/s: 3D ankle speed under which feet count as still (gravity estimate)
    stand_speed: float = 0.15  # body heights/s: foot landmarks slower than this in the image stand still
    contact_height: float = 0.08  # m: a still foot is in contact if its sole is this close to the lowest
    pin_feet: bool = True  # keep contacting feet on z = 0 and in place
    max_root_speed: float = 6.0  # m/s: faster root steps mark frames as not the subject (lost)
    max_stature_change: float = 0.10  # relative: larger stature steps, too
    repair_flips: bool = True  # find and undo left/right + front/back mirror flips (turns)
    flips: FlipConfig = field(default_factory=FlipConfig)


@dataclass(frozen=True)
class VideoFit:
    """The fitted clip plus what the report and the preview need."""

    clip: HumanClip
    offsets: np.ndarray  # (24, 3) the clip's skeleton (z-up rest convention)
    camera: PinholeCamera
    grounding: Grounding
    contacts: Contacts
    ik: IKResult
    track: LandmarkTrack
    landmark_joints: np.ndarray  # (T, 24, 3) raw hip-centred SMPL joints from the landmarks [m], NaN in gaps
    scale: float  # factor applied to MediaPipe's metric landmarks
    identity: IdentityCheck  # which detected frames were kept (the subject, moving plausibly)
    flipped: np.ndarray  # (T,) frames whose mirror-image landmarks were repaired
    raw_root: np.ndarray  # (T, 3) per-frame root from the image before any check [m, MediaPipe's scale], camera


def limit_hand_bend(joints: np.ndarray, max_deg: float = MAX_WRIST_BEND_DEG) -> np.ndarray:
    """Turn each hand target into a cone of ``max_deg`` around its forearm, keeping its distance.

    The hand joint comes from the finger-knuckle landmarks, which swing wildly when the hand is small
    or hidden; a human wrist bends at most about 80 degrees, and a wild hand point would spin the wrist.
    """
    out = joints.copy()
    cos_max, sin_max = np.cos(np.deg2rad(max_deg)), np.sin(np.deg2rad(max_deg))
    for hand, wrist, elbow in ((_J["left_hand"], _J["left_wrist"], _J["left_elbow"]),
                               (_J["right_hand"], _J["right_wrist"], _J["right_elbow"])):
        v = joints[:, hand] - joints[:, wrist]
        length = np.linalg.norm(v, axis=-1, keepdims=True)
        a = joints[:, wrist] - joints[:, elbow]
        a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-9)
        u = v / np.maximum(length, 1e-9)
        cos = np.sum(u * a, axis=-1, keepdims=True)
        perp = u - cos * a
        perp = perp / np.maximum(np.linalg.norm(perp, axis=-1, keepdims=True), 1e-9)
        clamped = a * cos_max + perp * sin_max
        out[:, hand] = joints[:, wrist] + length * np.where(cos < cos_max, clamped, u)
    return out


def estimate_offsets(joints: np.ndarray, conf: np.ndarray, min_conf: float = 0.5) -> np.ndarray:
    """Skeleton (24, 3) with the built-in bone directions and this clip's bone lengths.

    Each bone length is the median over frames where both ends are confidently seen (all frames when
    there are fewer than 5 such), averaged with its mirror bone; bones never seen keep the built-in
    length scaled by the median ratio of the seen ones.
    """
    base = smpl.BUILTIN_OFFSETS_ZUP
    parents = np.asarray(smpl.PARENTS)
    lengths = np.full(smpl.NUM_JOINTS, np.nan)
    for k in range(1, smpl.NUM_JOINTS):
        d = np.linalg.norm(joints[:, k] - joints[:, parents[k]], axis=-1)
        ok = np.isfinite(d) & (np.minimum(conf[:, k], conf[:, parents[k]]) >= min_conf)
        if ok.sum() < 5:
            ok = np.isfinite(d)
        if ok.any():
            lengths[k] = np.median(d[ok])
    mirror = np.asarray(smpl.MIRROR)
    lengths[1:] = np.nanmean(np.stack([lengths[1:], lengths[mirror[1:]]]), axis=0)
    base_len = np.linalg.norm(base, axis=1)
    ratio = np.nanmedian(lengths[1:] / base_len[1:])
    lengths = np.where(np.isfinite(lengths), lengths, base_len * ratio)
    out = base / np.maximum(base_len[:, None], 1e-12) * lengths[:, None]
    out[0] = base[0] * ratio
    return out


def bone_length_cv(joints: np.ndarray, valid: np.ndarray | None = None) -> float:
    """Mean over bones of the coefficient of variation (std / mean) of the bone length over frames."""
    parents = np.asarray(smpl.PARENTS)
    cvs = []
    for k in range(1, smpl.NUM_JOINTS):
        d = np.linalg.norm(joints[:, k] - joints[:, parents[k]], axis=-1)
        ok = np.isfinite(d) if valid is None else (valid[:, k] & valid[:, parents[k]] & np.isfinite(d))
        if ok.sum() >= 2 and np.mean(d[ok]) > 1e-6:
            cvs.append(np.std(d[ok]) / np.mean(d[ok]))
    return float(np.mean(cvs)) if cvs else float("nan")


def fit_track(track: LandmarkTrack, cfg: FitConfig = FitConfig(), source: str = "") -> VideoFit:
    """Fit a grounded SMPL clip to a landmark track. Raises :class:`VideoError` when nobody was seen."""
    if track.num_frames < 2:
        raise VideoError(source or "<landmarks>", f"need at least 2 frames, got {track.num_frames}")
    if not track.detected.any():
        raise VideoError(source or "<landmarks>", f"no person found in any of the {track.num_frames} frames")
    fps = track.fps
    cam = PinholeCamera.default_for(*track.image_size, focal_px=cfg.focal_px)
    vis0 = np.where(track.detected[:, None], track.visibility, 0.0)
    world0 = np.where(track.detected[:, None, None], track.world_xyz, np.nan)
    raw_root = solve_root_translation(world0, track.image_xy, vis0, cam)
    # in MediaPipe's own metric scale (a human-sized body), before --height rescales the scene
    identity = check_identity(raw_root, landmark_stature(world0), track.detected, fps, cfg.max_root_speed,
                              cfg.max_stature_change)
    if not identity.kept.any():
        raise VideoError(source or "<landmarks>", "no frame of the track moves plausibly enough to fit")
    flipped = detect_flips(track, identity.kept, cfg.flips) if cfg.repair_flips else np.zeros(track.num_frames, bool)
    track = mirror_frames(track, flipped, body_up(track.world_xyz, identity.kept & ~flipped))
    reported = track
    track = replace(track, detected=identity.kept)
    vis = np.where(track.detected[:, None], track.visibility, 0.0)
    seen = vis >= cfg.min_visibility
    world = fill_gaps(track.world_xyz, seen | track.detected[:, None])  # a detected but dim landmark is
    image = fill_gaps(track.image_xy, seen | track.detected[:, None])  # still MediaPipe's best guess
    world = fill_gaps(world, np.repeat(track.detected[:, None], 33, axis=1))
    image = fill_gaps(image, np.repeat(track.detected[:, None], 33, axis=1))

    raw = smpl_joints_from_landmarks(np.where(track.detected[:, None, None], track.world_xyz, np.nan))
    conf = smpl_confidence(vis)
    joints_local = smpl_joints_from_landmarks(world)  # (T, 24, 3) camera axes, hip-centred

    offsets = estimate_offsets(joints_local, conf, cfg.min_visibility)
    scale = 1.0 if cfg.height_m is None else cfg.height_m / smpl.stature(offsets)
    offsets = offsets * scale
    joints_local = joints_local * scale

    root = solve_root_translation(world * scale, image, vis, cam)
    root = fill_gaps(root[:, None], np.isfinite(root[:, None, 0]))[:, 0]
    # depth from the body's size in pixels glitches for a frame or two (e.g. right after the pose model
    # finds the person again): a running median over 5 frames removes that before the low-pass
    depth = median_filter(root[:, 2], size=5, mode="nearest") if len(root) >= 5 else root[:, 2]
    root = np.concatenate([lowpass(root[:, :2], fps, cfg.root_cutoff_hz),
                           lowpass(depth[:, None], fps, cfg.depth_cutoff_hz)], axis=1)
    body = lowpass(joints_local, fps, cfg.joint_cutoff_hz)
    for hand, wrist in ((_J["left_hand"], _J["left_wrist"]), (_J["right_hand"], _J["right_wrist"])):
        body[:, hand] = body[:, wrist] + lowpass(joints_local[:, hand] - joints_local[:, wrist], fps,
                                                 cfg.hand_cutoff_hz)
    joints_cam = limit_hand_bend(body) + root[:, None]

    grounding = estimate_grounding(joints_cam, fps, offsets, cfg.contact_speed)
    targets = grounding.to_world(joints_cam)
    weights = np.where(conf >= cfg.min_visibility, conf, GAP_WEIGHT)
    ik = solve_ik(targets, weights, offsets, iterations=cfg.ik_iterations)

    trans = ik.trans.copy()
    joints = ik.joints.copy()
    standing = image_contacts(image, fps, cfg.stand_speed) & track.detected[:, None]
    contacts = pin_feet(joints, offsets, fps, standing, cfg.contact_height, cfg.root_cutoff_hz)
    if cfg.pin_feet:
        trans += contacts.shift
        joints += contacts.shift[:, None]
        # second pass: planted feet stay put, the legs take up the difference
        planted = planted_foot_targets(targets + contacts.shift[:, None], joints, contacts.contact, offsets, fps)
        w2 = weights.copy()
        feet = [j for ids in FEET for j in ids]
        w2[:, feet] = np.where(contacts.contact.repeat(2, axis=1), PLANTED_WEIGHT, w2[:, feet])
        ik = solve_ik(planted, w2, offsets, iterations=cfg.ik_iterations, init=replace(ik, trans=trans))
        trans, joints = ik.trans.copy(), ik.joints.copy()
    poses = ik.poses.reshape(-1, 72)
    clip = HumanClip(fps=fps, joint_names=smpl.JOINT_NAMES, joints=joints, poses=poses, trans=trans,
                     betas=np.zeros(10), gender="neutral", confidence=np.clip(conf, 0.0, 1.0),
                     source=f"rpgkit video ({track.backend}){': ' + source if source else ''}")
    return VideoFit(clip, offsets, cam, grounding, contacts, ik, reported, raw * scale, scale, identity, flipped,
                    raw_root)
