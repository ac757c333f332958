"""Human motion readers: AMASS (y-up / z-up), BVH (channels, orders, units), GVHMR, rpgkit clip."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rpgkit.errors import MotionFormatError, UnknownNameError
from rpgkit.human import HumanClip, load_human_clip, read_human_motion, smpl
from rpgkit.human.bvh import PRESETS


def _amass_z_up(T=20, seed=0):
    rng = np.random.default_rng(seed)
    poses = rng.normal(scale=0.15, size=(T, 72))
    poses[:, :3] = (Rotation.from_euler("z", 0.3) * Rotation.from_euler("x", np.pi / 2)).as_rotvec()
    trans = np.column_stack([np.linspace(0, 1, T), np.zeros(T), np.full(T, 0.9)])
    return poses, trans


def test_amass_z_up_and_y_up_give_the_same_z_up_joints(tmp_path):
    poses, trans = _amass_z_up()
    np.savez(tmp_path / "zup.npz", poses=poses, trans=trans, betas=np.zeros(16), gender="male",
             mocap_framerate=120.0)
    # The same motion in a y-up world (SMPL's own frame): undo the +90 deg x turn.
    back = Rotation.from_matrix(smpl.ZUP_FROM_SMPL.T)
    p_y = poses.copy()
    p_y[:, :3] = (back * Rotation.from_rotvec(poses[:, :3])).as_rotvec()
    off0 = smpl.builtin_offsets()[0]
    t_y = back.apply(trans + off0) - off0
    np.savez(tmp_path / "yup.npz", poses=p_y, trans=t_y, betas=np.zeros(16), gender="male", fps=120)
    a = read_human_motion(tmp_path / "zup.npz")
    b = read_human_motion(tmp_path / "yup.npz", fmt="amass")
    assert a.fps == 120 and b.fps == 120 and a.gender == "male"
    np.testing.assert_allclose(a.joints, b.joints, atol=1e-9)
    assert (a.joint("head")[:, 2] > a.joint("pelvis")[:, 2] + 0.3).all()


@pytest.mark.parametrize("width", [156, 165])
def test_amass_smplh_smplx_poses(tmp_path, width):
    poses, trans = _amass_z_up()
    wide = np.zeros((len(poses), width))
    wide[:, :66] = poses[:, :66]
    np.savez(tmp_path / "h.npz", poses=wide, trans=trans, betas=np.zeros(16), mocap_framerate=60)
    clip = read_human_motion(tmp_path / "h.npz")
    p24 = poses.copy()
    p24[:, 66:] = 0
    np.testing.assert_allclose(clip.joints, smpl.smpl_fk(p24, trans), atol=1e-9)
    assert clip.poses.shape == (len(poses), width)


def test_amass_errors_name_file_and_field(tmp_path):
    np.savez(tmp_path / "bad.npz", poses=np.zeros((5, 72)), trans=np.zeros((5, 3)))
    with pytest.raises(MotionFormatError, match=r"bad.npz.*mocap_framerate"):
        read_human_motion(tmp_path / "bad.npz")
    np.savez(tmp_path / "bad2.npz", poses=np.zeros((5, 70)), trans=np.zeros((5, 3)), fps=30)
    with pytest.raises(MotionFormatError, match=r"'poses'.*72"):
        read_human_motion(tmp_path / "bad2.npz")
    with pytest.raises(UnknownNameError, match="valid formats"):
        read_human_motion(tmp_path / "bad2.npz", fmt="fbx")


def test_clip_roundtrip_and_plain_amass_load(tmp_path):
    poses, trans = _amass_z_up()
    np.savez(tmp_path / "a.npz", poses=poses, trans=trans, betas=np.zeros(10), mocap_framerate=30)
    clip = load_human_clip(tmp_path / "a.npz")  # plain AMASS: joints from FK
    assert clip.joint_names == smpl.JOINT_NAMES
    conf = np.full(clip.joints.shape[:2], 0.5)
    from dataclasses import replace

    out = replace(clip, confidence=conf, source="test").save(tmp_path / "clip.npz")
    back = read_human_motion(out)
    np.testing.assert_array_equal(back.joints, clip.joints)
    np.testing.assert_array_equal(back.poses, clip.poses)
    np.testing.assert_array_equal(back.confidence, conf)
    assert back.source == "test" and back.fps == 30
    assert not list(tmp_path.glob(".clip*"))  # no temp files left
    with pytest.raises(MotionFormatError, match="joints"):
        HumanClip(fps=30, joint_names=("a",), joints=np.zeros((4, 2, 3))).save(tmp_path / "x.npz")
    assert not (tmp_path / "x.npz").exists()


def _write_bvh(path, names, parents, offsets, channels, motion, frame_time=1 / 30):
    children = {i: [j for j, p in enumerate(parents) if p == i] for i in range(len(names))}
    lines = ["HIERARCHY"]

    def emit(j, depth):
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if parents[j] < 0 else 'JOINT'} {names[j]}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {' '.join(f'{v:.6f}' for v in offsets[j])}")
        lines.append(f"{pad}  CHANNELS {len(channels[j])} {' '.join(channels[j])}")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 0 1", pad + "  }"])
        lines.append(pad + "}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {len(motion)}", f"Frame Time: {frame_time:.7f}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in motion]
    path.write_text("\n".join(lines) + "\n")


def _lafan_like(order="ZYX", scale=100.0, six=False):
    """A small LAFAN1-named skeleton, y-up, standing, with known joint positions at frame 0."""
    t = PRESETS["lafan1"]
    names = ["Hips", t["left_hip"], t["left_knee"], t["left_ankle"], t["left_foot"], t["right_hip"],
             t["right_knee"], t["right_ankle"], t["right_foot"], "Spine", "Spine1", "Spine2", "Neck", "Head",
             t["left_collar"], t["left_shoulder"], t["left_elbow"], t["left_wrist"], t["right_collar"],
             t["right_shoulder"], t["right_elbow"], t["right_wrist"]]
    parents = [-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 12, 11, 14, 15, 16, 11, 18, 19, 20]
    o = np.array([[0, 0.9, 0], [0.1, 0, 0], [0, -0.4, 0], [0, -0.4, 0], [0, -0.05, 0.1], [-0.1, 0, 0],
                  [0, -0.4, 0], [0, -0.4, 0], [0, -0.05, 0.1], [0, 0.1, 0], [0, 0.1, 0], [0, 0.1, 0],
                  [0, 0.15, 0], [0, 0.1, 0], [0.05, 0, 0], [0.1, 0, 0], [0.25, 0, 0], [0.25, 0, 0],
                  [-0.05, 0, 0], [-0.1, 0, 0], [-0.25, 0, 0], [-0.25, 0, 0]]) * scale
    rot = [f"{a}rotation" for a in order]
    pos = ["Xposition", "Yposition", "Zposition"]
    channels = [pos + rot] + [(pos + rot) if six else rot for _ in names[1:]]
    return names, parents, o, channels


@pytest.mark.parametrize("order,scale,six", [("ZYX", 100.0, False), ("XYZ", 1.0, False), ("ZXY", 100.0, True)])
def test_bvh_rotation_orders_units_and_y_up(tmp_path, order, scale, six):
    names, parents, off, channels = _lafan_like(order, scale, six)
    T = 3
    rng = np.random.default_rng(0)
    angles = np.zeros((T, len(names), 3))
    angles[1:, 2] = rng.normal(scale=30, size=(T - 1, 3))  # left knee, all three axes
    root_rot = Rotation.from_euler("y", 60, degrees=True)  # yaw about the (y) up axis, written in `order`
    knee_rot = Rotation.from_euler(order, angles[:, 2], degrees=True)
    angles[:, 0] = root_rot.as_euler(order, degrees=True)
    rows = []
    for t in range(T):
        row = []
        for j in range(len(names)):
            if len(channels[j]) == 6:
                row += list(off[j] if j else [0.5 * scale, 0.9 * scale, 0.0])
            row += list(angles[t, j])
        rows.append(row)
    path = tmp_path / "walk.bvh"
    _write_bvh(path, names, parents, off, channels, np.array(rows))
    clip = read_human_motion(path)
    assert clip.fps == 30 and "lafan1" in clip.source
    J = clip.joint
    # z-up metres: pelvis at 0.9 m, head above it, ankle 0.8 m below the hip.
    np.testing.assert_allclose(J("pelvis")[:, 2], 0.9, atol=1e-6)
    np.testing.assert_allclose(J("head")[:, 2], 0.9 + 0.55, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(J("left_ankle") - J("left_knee"), axis=1), 0.4, atol=1e-6)
    # Ankle under the rotated knee: knee->ankle bone turned by root * knee rotation (y-up -> z-up).
    bone_y_up = (root_rot * knee_rot).apply(np.array([0, -0.4, 0]))
    to_z = smpl.ZUP_FROM_SMPL
    np.testing.assert_allclose(J("left_ankle") - J("left_knee"), bone_y_up @ to_z.T, atol=1e-5)


def test_bvh_unknown_skeleton_lists_joints_and_mapping(tmp_path):
    names, parents, off, channels = _lafan_like()
    renamed = [f"bone{i}" for i in range(len(names))]
    path = tmp_path / "odd.bvh"
    _write_bvh(path, renamed, parents, off, channels, np.zeros((2, 3 + 3 * len(names))))
    with pytest.raises(MotionFormatError) as e:
        read_human_motion(path)
    msg = str(e.value)
    assert "odd.bvh" in msg and "bone13" in msg and "--bvh-map" in msg and "left_knee" in msg
    mapping = {k: renamed[names.index(v)] for k, v in PRESETS["lafan1"].items()}
    clip = read_human_motion(path, bvh_map=mapping)
    assert "left_knee" in clip.joint_names and "custom" in clip.source
    with pytest.raises(UnknownNameError, match="valid BVH presets"):
        read_human_motion(path, bvh_preset="mixamo")


def test_gvhmr_results(tmp_path):
    import torch

    poses, trans = _amass_z_up(T=10)
    # GVHMR's world is y-up: express the z-up motion there.
    back = Rotation.from_matrix(smpl.ZUP_FROM_SMPL.T)
    orient = (back * Rotation.from_rotvec(poses[:, :3])).as_rotvec()
    off0 = smpl.builtin_offsets()[0]
    transl = back.apply(trans + off0) - off0
    res = {"smpl_params_global": {"global_orient": torch.tensor(orient), "body_pose": torch.tensor(poses[:, 3:66]),
                                  "betas": torch.zeros(10, 10), "transl": torch.tensor(transl)}}
    torch.save(res, tmp_path / "hmr4d_results.pt")
    clip = read_human_motion(tmp_path / "hmr4d_results.pt")
    p = poses.copy()
    p[:, 66:] = 0
    np.testing.assert_allclose(clip.joints, smpl.smpl_fk(p, trans), atol=1e-9)
    torch.save({"foo": 1}, tmp_path / "bad.pt")
    with pytest.raises(MotionFormatError, match="smpl_params_global"):
        read_human_motion(tmp_path / "bad.pt")


def test_real_bandai_and_asap_inputs(rpgkit_data):
    for path in sorted((rpgkit_data / "bandai").glob("*.bvh")):
        clip = read_human_motion(path)
        J = clip.joint
        assert clip.fps == 30 and "bandai" in clip.source and len(clip.joint_names) == 21
        leg = np.median(np.linalg.norm(J("left_knee") - J("left_hip"), axis=1))
        assert 0.3 < leg < 0.5, path.name  # metres
        assert np.median(J("head")[:, 2] - J("pelvis")[:, 2]) > 0.4  # z-up
        assert -0.05 < np.percentile(J("left_foot")[:, 2], 5) < 0.1  # on the ground
    for path in sorted((rpgkit_data / "asap/smpl").glob("*.npz")):
        clip = read_human_motion(path)
        assert clip.fps == 30 and clip.joints.shape[1] == 24
        assert np.median(clip.joint("head")[:, 2] - clip.joint("pelvis")[:, 2]) > 0.4
