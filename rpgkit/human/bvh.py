"""BVH motion capture: parser, batched forward kinematics, and SMPL-name presets.

Handles 3-channel (rotation) and 6-channel (position + rotation) joints, any rotation order (intrinsic,
as the channel list reads), centimetres or metres (detected from body size) and y-up worlds (turned to
z-up). The output :class:`HumanClip` holds the joints that map to SMPL-24 names, under those names.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from rpgkit.errors import MotionFormatError
from rpgkit.human import smpl
from rpgkit.human.clip import HumanClip


@dataclass(frozen=True)
class BvhSkeleton:
    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray  # (J, 3), file units
    channels: tuple[tuple[str, ...], ...]  # per joint, e.g. ("Xposition", ..., "Zrotation", ...)


def _preset(pelvis, hip, knee, ankle, foot, collar, shoulder, elbow, wrist, spine, neck, head) -> dict[str, str]:
    """SMPL name -> BVH name. ``hip`` etc. are format strings over {L}/{R} side tags."""
    out = {"pelvis": pelvis, "neck": neck, "head": head}
    out.update({f"spine{i + 1}": s for i, s in enumerate(spine) if s})
    for side, tag in (("left", "L"), ("right", "R")):
        for smpl_name, fmt in (("hip", hip), ("knee", knee), ("ankle", ankle), ("foot", foot),
                               ("collar", collar), ("shoulder", shoulder), ("elbow", elbow), ("wrist", wrist)):
            if fmt:
                out[f"{side}_{smpl_name}"] = fmt.format(S=tag, Side="Left" if tag == "L" else "Right")
    return out


# Name presets: SMPL-24 joint -> BVH joint.
PRESETS: dict[str, dict[str, str]] = {
    # Bandai Namco Research Motiondataset (joint_Root / Hips / UpperLeg_L ...).
    "bandai": _preset("Hips", "UpperLeg_{S}", "LowerLeg_{S}", "Foot_{S}", "Toes_{S}", "Shoulder_{S}",
                      "UpperArm_{S}", "LowerArm_{S}", "Hand_{S}", ("Spine", None, "Chest"), "Neck", "Head"),
    # Ubisoft LAFAN1.
    "lafan1": _preset("Hips", "{Side}UpLeg", "{Side}Leg", "{Side}Foot", "{Side}Toe", "{Side}Shoulder",
                      "{Side}Arm", "{Side}ForeArm", "{Side}Hand", ("Spine", "Spine1", "Spine2"), "Neck", "Head"),
    # CMU mocap as BVH (cgspeed conversion).
    "cmu": _preset("Hips", "{Side}UpLeg", "{Side}Leg", "{Side}Foot", "{Side}ToeBase", "{Side}Shoulder",
                   "{Side}Arm", "{Side}ForeArm", "{Side}Hand", ("LowerBack", "Spine", "Spine1"), "Neck1", "Head"),
}
# Joints the retargeter cannot do without.
REQUIRED: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)

_MAPPING_HELP = ("pass a mapping from SMPL joint names to this file's joints, e.g. "
                 "--bvh-map 'pelvis=Hips,left_hip=LThigh,...' or --bvh-map map.json "
                 f"(needed: {list(REQUIRED)}; optional: the other SMPL-24 names)")


def parse_bvh(path: str | Path) -> tuple[BvhSkeleton, np.ndarray, float]:
    """Read a BVH file. Returns (skeleton, motion (T, C) channel values, frame time [s])."""
    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    text = path.read_text(errors="replace")
    head, sep, motion = text.partition("MOTION")
    if not sep or "HIERARCHY" not in head:
        raise MotionFormatError(path, "HIERARCHY", "not a BVH file (expected HIERARCHY ... MOTION sections)")
    tokens = head.split()
    names, parents, offsets, channels = [], [], [], []
    stack: list[int] = []
    i = tokens.index("HIERARCHY") + 1
    pending_end = False
    while i < len(tokens):
        tok = tokens[i]
        if tok in ("ROOT", "JOINT"):
            names.append(tokens[i + 1])
            parents.append(stack[-1] if stack else -1)
            offsets.append(np.zeros(3))
            channels.append(())
            i += 2
        elif tok == "End":
            pending_end = True
            i += 2
        elif tok == "{":
            stack.append(-2 if pending_end else len(names) - 1)
            pending_end = False
            i += 1
        elif tok == "}":
            stack.pop()
            i += 1
        elif tok == "OFFSET":
            if stack and stack[-1] >= 0:
                offsets[stack[-1]] = np.array([float(x) for x in tokens[i + 1:i + 4]])
            i += 4
        elif tok == "CHANNELS":
            n = int(tokens[i + 1])
            channels[stack[-1]] = tuple(tokens[i + 2:i + 2 + n])
            i += 2 + n
        else:
            raise MotionFormatError(path, "HIERARCHY", f"unexpected token {tok!r}")
    # Children of an End Site have parent -2 in the stack; none are joints, so parents are fine.
    m = re.search(r"Frames:\s*(\d+)\s*Frame Time:\s*([0-9.eE+-]+)", motion)
    if not m:
        raise MotionFormatError(path, "MOTION", "missing 'Frames:' / 'Frame Time:' lines")
    frames, frame_time = int(m.group(1)), float(m.group(2))
    try:
        data = np.array(motion[m.end():].split(), dtype=np.float64)
    except ValueError as exc:  # a word where a number should be
        raise MotionFormatError(path, "MOTION", f"non-numeric channel value ({exc})") from None
    nch = sum(len(c) for c in channels)
    if frames < 2 or data.size < frames * nch:
        raise MotionFormatError(path, "MOTION", f"expected {frames} frames x {nch} channels, got {data.size} values")
    skel = BvhSkeleton(tuple(names), tuple(parents), np.array(offsets), tuple(channels))
    return skel, data[: frames * nch].reshape(frames, nch), frame_time


def bvh_fk(skel: BvhSkeleton, motion: np.ndarray) -> np.ndarray:
    """World positions (T, J, 3) of all joints, file units and axes."""
    T, J = motion.shape[0], len(skel.names)
    glob_R = np.empty((T, J, 3, 3))
    pos = np.empty((T, J, 3))
    col = 0
    for j in range(J):
        ch = skel.channels[j]
        vals = motion[:, col:col + len(ch)]
        col += len(ch)
        trans = np.broadcast_to(skel.offsets[j], (T, 3)).copy()
        rot_axes = "".join(c[0].upper() for c in ch if c.endswith("rotation"))
        for k, c in enumerate(ch):
            if c.endswith("position"):
                trans[:, "XYZ".index(c[0].upper())] = vals[:, k]
        if rot_axes:
            angles = vals[:, [k for k, c in enumerate(ch) if c.endswith("rotation")]]
            local = Rotation.from_euler(rot_axes, angles, degrees=True).as_matrix()  # upper case: intrinsic
        else:
            local = np.broadcast_to(np.eye(3), (T, 3, 3))
        p = skel.parents[j]
        if p < 0:
            glob_R[:, j], pos[:, j] = local, trans
        else:
            glob_R[:, j] = glob_R[:, p] @ local
            pos[:, j] = pos[:, p] + np.einsum("tij,tj->ti", glob_R[:, p], trans)
    return pos


def parse_mapping(text: str | None) -> dict[str, str] | None:
    """``'pelvis=Hips,left_hip=LThigh'`` or a JSON file path -> {smpl_name: bvh_name}."""
    if not text:
        return None
    p = Path(text)
    if p.suffix == ".json" and p.is_file():
        return {str(k): str(v) for k, v in json.loads(p.read_text()).items()}
    out = {}
    for item in text.split(","):
        if "=" not in item:
            raise MotionFormatError("--bvh-map", None, f"expected name=joint pairs, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def resolve_mapping(path: object, names: tuple[str, ...], preset: str = "auto",
                    mapping: dict[str, str] | None = None) -> tuple[str, dict[str, str]]:
    """Pick the preset (or use ``mapping``) and check the file has every required joint."""
    from rpgkit.errors import UnknownNameError

    if mapping is not None:
        bad = [k for k in mapping if k not in smpl.JOINT_NAMES]
        if bad:
            raise UnknownNameError("SMPL joint", bad[0], smpl.JOINT_NAMES)
        chosen, table = "custom", dict(mapping)
    elif preset == "auto":
        fits = [n for n, t in PRESETS.items() if all(t[r] in names for r in REQUIRED)]
        if not fits:
            raise MotionFormatError(path, "HIERARCHY", f"unknown skeleton (joints: {list(names)}); no preset "
                                    f"{list(PRESETS)} matches; {_MAPPING_HELP}")
        chosen, table = fits[0], PRESETS[fits[0]]
    elif preset in PRESETS:
        chosen, table = preset, PRESETS[preset]
    else:
        raise UnknownNameError("BVH preset", preset, [*PRESETS, "auto"])
    missing = [r for r in REQUIRED if table.get(r) not in names]
    if missing:
        raise MotionFormatError(path, "HIERARCHY", f"skeleton lacks {[table.get(r, r) for r in missing]} for "
                                f"{missing} (joints: {list(names)}); {_MAPPING_HELP}")
    return chosen, {k: v for k, v in table.items() if v in names}


def read_bvh(path: str | Path, preset: str = "auto", mapping: dict[str, str] | None = None,
             unit: str = "auto", up: str = "auto") -> HumanClip:
    """A z-up, metre :class:`HumanClip` (SMPL joint names) from a BVH file.

    Args:
        preset: ``auto`` (first of ``bandai``, ``lafan1``, ``cmu`` whose names all occur) or a preset name.
        mapping: SMPL name -> BVH joint name; overrides the preset.
        unit: ``auto`` (cm when the body is taller than 3 units), ``cm`` or ``m``.
        up: ``auto`` (pelvis -> head direction), ``y`` or ``z``.
    """
    skel, motion, frame_time = parse_bvh(path)
    chosen, table = resolve_mapping(path, skel.names, preset, mapping)
    pos = bvh_fk(skel, motion)
    order = [n for n in smpl.JOINT_NAMES if n in table]
    joints = pos[:, [skel.names.index(table[n]) for n in order]]
    head, pelvis = joints[:, order.index("head")], joints[:, order.index("pelvis")]
    span = float(np.median(np.linalg.norm(head - pelvis, axis=1)))
    if unit == "auto":
        unit = "cm" if span > 3.0 else "m"
    if unit not in ("cm", "m"):
        raise MotionFormatError(path, "unit", f"unknown unit {unit!r}; valid: ['auto', 'cm', 'm']")
    joints = joints * (0.01 if unit == "cm" else 1.0)
    from rpgkit.human.amass import turn_to_z_up

    if up == "auto":
        u = np.median(head - pelvis, axis=0)
        axis = np.zeros(3)
        axis[int(np.argmax(np.abs(u)))] = np.sign(u[int(np.argmax(np.abs(u)))])
    elif up in ("y", "z"):
        axis = np.eye(3)["xyz".index(up)]
    else:
        raise MotionFormatError(path, "up", f"unknown up axis {up!r}; valid: ['auto', 'y', 'z']")
    joints = joints @ turn_to_z_up(axis).T
    if frame_time <= 0:
        raise MotionFormatError(path, "Frame Time", f"expected a positive frame time, got {frame_time}")
    fps = 1.0 / frame_time
    fps = float(round(fps)) if abs(fps - round(fps)) < 1e-3 * fps else fps  # 0.0333333 s -> 30 Hz
    clip = HumanClip(fps=fps, joint_names=tuple(order), joints=joints,
                     source=f"bvh:{Path(path).name} (preset {chosen}, {unit})")
    return clip.validate(path)
