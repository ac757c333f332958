"""MotionLib queries (interpolation, slerp, velocities, clamp/loop, future frames) and RPG schedulers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from rpgkit.errors import MotionFormatError, RpgkitError, UnknownNameError
from rpgkit.motionlib import MotionLib, RobotMotion, time_jump, transition
from rpgkit.robot import g1

J23 = g1.joint_names("g1_23dof")


def make_motion(T=11, fps=10.0, skill="s", root_vel=(0.0, 0.0, 0.0), yaw_rate=0.0, joint_rate=0.0,
                root_quat=None, joint_pos=None) -> RobotMotion:
    """A synthetic 23-DOF motion: constant root velocity, yaw rate [rad/s] and joint rate [rad/s]."""
    t = np.arange(T) / fps
    root_pos = np.array([0.0, 0.0, 0.8]) + t[:, None] * np.asarray(root_vel)
    if root_quat is None:
        root_quat = Rotation.from_euler("z", (yaw_rate * t)[:, None]).as_quat()[:, [3, 0, 1, 2]]
    if joint_pos is None:
        joint_pos = np.zeros((T, 23)) + 0.1 + joint_rate * t[:, None]
    return RobotMotion(fps=fps, robot="g1_23dof", joint_names=J23, joint_pos=joint_pos, root_pos=root_pos,
                       root_quat=root_quat, skill=skill)


@pytest.fixture(scope="module")
def lib() -> MotionLib:
    ramp = np.linspace(0.0, 1.0, 11)[:, None] * np.ones((1, 23))  # joint k = frame / 10
    return MotionLib.load([make_motion(joint_pos=ramp, skill="ramp"),
                           make_motion(T=21, fps=20.0, root_vel=(1.0, -0.5, 0.0), yaw_rate=0.8,
                                       joint_rate=0.3, skill="walk"),
                           make_motion(T=6, fps=5.0, skill="ramp")])


def test_metadata(lib):
    assert lib.num_motions == 3
    assert lib.skills == ["ramp", "walk", "ramp"]
    assert lib.skill_names == ["ramp", "walk"]
    assert lib.motion_ids_of_skill("ramp").tolist() == [0, 2]
    assert lib.motion_ids_of_skill("walk").dtype == torch.long
    assert torch.allclose(lib.lengths, torch.tensor([1.0, 1.0, 1.0]))
    assert lib.num_frames.tolist() == [11, 21, 6]
    assert lib.fps.tolist() == [10.0, 20.0, 5.0]
    with pytest.raises(UnknownNameError, match="valid skills: \\['ramp', 'walk'\\]"):
        lib.motion_ids_of_skill("kick")


def test_shapes(lib):
    ids = torch.tensor([0, 1, 2, 1])
    s = lib.query(ids, torch.tensor([0.0, 0.3, 0.9, 2.0]))
    assert s.root_pos.shape == (4, 3) and s.root_quat.shape == (4, 4)
    assert s.joint_pos.shape == (4, 23) and s.joint_vel.shape == (4, 23)
    assert s.body_pos.shape == (4, 27, 3) and s.body_quat.shape == (4, 27, 4)
    assert s.body_lin_vel.shape == (4, 27, 3) and s.body_ang_vel.shape == (4, 27, 3)
    assert s.contact.shape == (4, 2) and s.phase.shape == (4,)
    f = lib.query_future(ids, torch.zeros(4), steps=(1, 2, 5), dt=0.02)
    assert f.body_pos.shape == (4, 3, 27, 3) and f.phase.shape == (4, 3) and f.joint_pos.shape == (4, 3, 23)


def test_linear_interpolation_hand_computed(lib):
    # Motion 0: joint value = frame / 10 at 10 fps, so at t = 0.37 s (frame 3.7) it is 0.37.
    s = lib.query(torch.tensor([0, 0]), torch.tensor([0.37, 0.05]))
    assert torch.allclose(s.joint_pos[0], torch.full((23,), 0.37), atol=1e-6)
    assert torch.allclose(s.joint_pos[1], torch.full((23,), 0.05), atol=1e-6)
    # Motion 1: root moves at (1, -0.5, 0) m/s from (0, 0, 0.8).
    s = lib.query(torch.tensor([1]), torch.tensor([0.613]))
    assert torch.allclose(s.root_pos[0], torch.tensor([0.613, -0.3065, 0.8]), atol=1e-5)


def test_slerp_midpoint():
    # Two frames 90 deg apart about z: the midpoint must be the 45 deg rotation (lerp+normalise
    # would also give it; the quarter point separates slerp from nlerp).
    q = Rotation.from_euler("z", [[0.0], [90.0]], degrees=True).as_quat()[:, [3, 0, 1, 2]]
    m = make_motion(T=2, fps=1.0, root_quat=q)
    lib = MotionLib.load(m)
    s = lib.query(torch.tensor([0, 0]), torch.tensor([0.5, 0.25]))
    got = Rotation.from_quat(s.root_quat.double().numpy()[:, [1, 2, 3, 0]]).as_euler("zyx", degrees=True)[:, 0]
    assert got == pytest.approx([45.0, 22.5], abs=1e-4)
    # The pelvis point carries the root orientation.
    assert torch.allclose(s.body_quat[:, 0], s.root_quat, atol=1e-6)


def test_slerp_takes_short_way_round():
    # q and -q are the same rotation: frames stored with opposite signs must not spin the long way.
    q0 = Rotation.from_euler("z", 10, degrees=True).as_quat()[[3, 0, 1, 2]]
    q1 = -Rotation.from_euler("z", 30, degrees=True).as_quat()[[3, 0, 1, 2]]
    lib = MotionLib.load(make_motion(T=2, fps=1.0, root_quat=np.stack([q0, q1])))
    s = lib.query(torch.tensor([0]), torch.tensor([0.5]))
    yaw = Rotation.from_quat(s.root_quat.double().numpy()[:, [1, 2, 3, 0]]).as_euler("zyx", degrees=True)[0, 0]
    assert yaw == pytest.approx(20.0, abs=1e-4)


def test_slerp_near_half_turn_between_frames():
    # 170 deg between frames (quaternion angle ~pi/2, the largest the series has to cover).
    q = Rotation.from_euler("x", [[0.0], [170.0]], degrees=True).as_quat()[:, [3, 0, 1, 2]]
    lib = MotionLib.load(make_motion(T=2, fps=1.0, root_quat=q))
    a = torch.linspace(0, 1, 11)
    s = lib.query(torch.zeros(11, dtype=torch.long), a)
    got = Rotation.from_quat(s.root_quat.double().numpy()[:, [1, 2, 3, 0]]).as_rotvec()[:, 0]
    assert np.degrees(got) == pytest.approx(170.0 * a.double().numpy(), abs=1e-4)
    assert torch.allclose(s.root_quat.norm(dim=-1), torch.ones(11), atol=1e-6)


def test_slerp_series_is_slerp_for_any_angle():
    from rpgkit.motionlib.motion_lib import slerp_series, slerp_tangents

    rot = Rotation.random(200, random_state=0)
    q = rot.as_quat()[:, [3, 0, 1, 2]].reshape(100, 2, 4)  # 100 "frames" of 2 quats, random angles
    theta, perp = slerp_tangents(q)
    assert theta.max() <= np.pi / 2 + 1e-12
    coef = slerp_series(q, perp, theta, tol=1e-9)  # (F, K+1, Q, 4)
    a = np.linspace(0, 1, 9)
    series = np.einsum("ak,fkqc->afqc", a[:, None] ** np.arange(coef.shape[1]), coef)
    exact = (np.cos(a[:, None, None, None] * theta[None, ..., None]) * q[None]
             + np.sin(a[:, None, None, None] * theta[None, ..., None]) * perp[None])
    assert np.abs(series - exact)[:, :-1].max() < 1e-8
    # and exact slerp itself reaches the next frame (up to sign) at a = 1
    nxt = exact[-1, :-1]
    assert np.allclose(np.abs(np.sum(nxt * q[1:], axis=-1)), 1.0, atol=1e-9)


def test_slerp_matches_scipy_on_real_motion(rpgkit_data):
    from scipy.spatial.transform import Slerp

    lib = MotionLib.load(rpgkit_data / "pbhc" / "Side_kick.pkl")
    m = lib.motions[0]
    t = torch.rand(500, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * m.duration
    s = lib.query(torch.zeros(500, dtype=torch.long), t.float())
    frames = np.arange(m.num_frames) / m.fps
    for name in ("pelvis", "left_ankle_roll_link", "right_elbow_link", "head_link"):
        b = g1.TRACKED_POINT_NAMES.index(name)
        slerp = Slerp(frames, Rotation.from_quat(m.body_quat_w[:, b, [1, 2, 3, 0]]))
        ref = slerp(s.phase.double().numpy() * m.duration)
        got = Rotation.from_quat(s.body_quat[:, b].double().numpy()[:, [1, 2, 3, 0]])
        assert (got.inv() * ref).magnitude().max() < 1e-5  # rad


def test_velocities_of_constant_velocity_motion(lib):
    ids = torch.tensor([1, 1, 1])
    s = lib.query(ids, torch.tensor([0.0, 0.5, 1.0]))  # includes both ends (one-sided differences)
    assert torch.allclose(s.root_lin_vel, torch.tensor([1.0, -0.5, 0.0]).expand(3, 3), atol=1e-5)
    assert torch.allclose(s.root_ang_vel, torch.tensor([0.0, 0.0, 0.8]).expand(3, 3), atol=1e-5)
    assert torch.allclose(s.joint_vel, torch.full((3, 23), 0.3), atol=1e-5)
    assert torch.allclose(s.body_lin_vel[:, 0], s.root_lin_vel, atol=1e-5)
    assert torch.allclose(s.body_ang_vel[:, 0], s.root_ang_vel, atol=1e-5)


def test_body_velocities_of_rigid_motion():
    # Joints fixed: every point turns with the root (omega_z = 0.8) and moves with v_root + omega x r.
    lib = MotionLib.load(make_motion(T=21, fps=20.0, root_vel=(1.0, -0.5, 0.0), yaw_rate=0.8))
    s = lib.query(torch.tensor([0]), torch.tensor([0.5]))
    assert torch.allclose(s.body_ang_vel[0], torch.tensor([0.0, 0.0, 0.8]).expand(27, 3), atol=1e-5)
    m = lib.motions[0]
    r = m.body_pos_w[10] - m.root_pos[10]
    v = np.array([1.0, -0.5, 0.0]) + np.cross([0.0, 0.0, 0.8], r)
    # Central differences of a circle of radius |r|: error ~ |r| (omega dt)^2 / 6, well below 1 mm/s.
    assert s.body_lin_vel[0].double().numpy() == pytest.approx(v, abs=1e-3)


def test_clamp_and_loop(lib):
    ids = torch.tensor([0, 0, 0, 0])
    t = torch.tensor([-0.5, 1.0, 1.25, 2.3])
    c = lib.query(ids, t, end="clamp")
    assert torch.allclose(c.joint_pos[:, 0], torch.tensor([0.0, 1.0, 1.0, 1.0]), atol=1e-6)
    assert torch.allclose(c.phase, torch.tensor([0.0, 1.0, 1.0, 1.0]))
    lp = lib.query(ids, t, end="loop")
    assert torch.allclose(lp.joint_pos[:, 0], torch.tensor([0.5, 0.0, 0.25, 0.3]), atol=1e-5)
    assert torch.allclose(lp.phase, torch.tensor([0.5, 0.0, 0.25, 0.3]), atol=1e-5)
    assert torch.allclose(lib.phase(ids, t, end="loop"), lp.phase)
    with pytest.raises(UnknownNameError, match="'clamp', 'loop'"):
        lib.query(ids, t, end="bounce")


def test_future_frames_match_single_queries(lib):
    ids = torch.tensor([0, 1, 2])
    t = torch.tensor([0.1, 0.5, 0.97])
    f = lib.query_future(ids, t, steps=(1, 2), dt=0.02)
    for k, step in enumerate((1, 2)):
        s = lib.query(ids, t + step * 0.02)
        assert torch.equal(f.joint_pos[:, k], s.joint_pos)
        assert torch.equal(f.body_quat[:, k], s.body_quat)
        assert torch.equal(f.phase[:, k], s.phase)
    assert torch.allclose(f.joint_pos[0, :, 0], torch.tensor([0.12, 0.14]), atol=1e-6)
    assert f.phase[2, 1] == 1.0  # clamped at the end of motion 2


def test_query_exact_at_frames_matches_fk(lib):
    m = lib.motions[1]
    t = torch.arange(m.num_frames, dtype=torch.float32) / m.fps
    s = lib.query(torch.ones(m.num_frames, dtype=torch.long), t)
    assert np.allclose(s.body_pos.double().numpy(), m.body_pos_w, atol=1e-6)
    assert np.allclose(s.joint_pos.double().numpy(), m.joint_pos, atol=1e-6)


def test_contact_from_feet_when_file_has_none(lib):
    # Motion 2 stands still: both feet on the floor the whole time.
    s = lib.query(torch.tensor([2]), torch.tensor([0.5]))
    assert s.contact.tolist() == [[1.0, 1.0]]


def test_sample_times_uniform_and_truncated(lib):
    g = torch.Generator().manual_seed(0)
    ids = torch.randint(3, (20000,), generator=g)
    t = lib.sample_times(ids, generator=g, truncate=0.25)
    assert t.min() >= 0 and t.max() <= 0.75
    assert float(t.mean()) == pytest.approx(0.375, abs=0.01)
    t2 = lib.sample_times(ids, generator=torch.Generator().manual_seed(1))
    assert float(t2.max()) == pytest.approx(1.0, abs=0.01)


def test_float64_and_bad_inputs():
    lib = MotionLib.load(make_motion(), dtype=torch.float64)
    assert lib.query(torch.tensor([0]), torch.tensor([0.3])).root_pos.dtype == torch.float64
    with pytest.raises(RpgkitError, match="no motions"):
        MotionLib([])
    with pytest.raises(MotionFormatError, match="file not found"):
        MotionLib.load("/nonexistent/clip.pkl")


def test_manifest(tmp_path):
    make_motion(skill="a").save(tmp_path / "m" / "one.npz")
    make_motion(T=5, skill="b").save(tmp_path / "m" / "two.npz")
    (tmp_path / "lib.yaml").write_text("motions:\n  - {file: m/one.npz, skill: punch}\n  - file: m/two.npz\n")
    lib = MotionLib.load(tmp_path / "lib.yaml")
    assert lib.skills == ["punch", "b"]
    assert MotionLib.load(tmp_path / "m").num_motions == 2
    (tmp_path / "bad.yaml").write_text("motions:\n  - {file: m/one.npz, skil: punch}\n")
    with pytest.raises(MotionFormatError, match=r"motions\[0\].*unknown keys \['skil'\]"):
        MotionLib.load(tmp_path / "bad.yaml")
    (tmp_path / "missing.yaml").write_text("motions:\n  - {file: m/three.npz}\n")
    with pytest.raises(MotionFormatError, match=r"motions\[0\]\.file.*not found"):
        MotionLib.load(tmp_path / "missing.yaml")


def test_train_and_eval_read_a_manifest_alike(tmp_path):
    """One reader (rpgkit.motionlib.manifest): the evaluator's skills are the motion library's, and both
    refuse the same bad entries (the evaluator used to accept unknown keys silently)."""
    from rpgkit.eval.evaluate import load_skills
    from rpgkit.motionlib.manifest import ManifestEntry, read_manifest

    make_motion(skill="a").save(tmp_path / "m" / "one.npz")
    make_motion(T=5, skill="b").save(tmp_path / "m" / "two.npz")
    (tmp_path / "train.yaml").write_text("motions:\n  - {file: m/one.npz, skill: punch, name: p1}\n"
                                         "  - {file: m/two.npz, skill: kick}\n")
    (tmp_path / "eval.yaml").write_text("skills:\n  - {name: punch, motion: m/one.npz}\n"
                                        "  - {name: kick, motion: m/two.npz}\n")
    one, two = (tmp_path / "m" / "one.npz").resolve(), (tmp_path / "m" / "two.npz").resolve()
    assert read_manifest(tmp_path / "train.yaml") == [ManifestEntry(one, "punch", "p1"), ManifestEntry(two, "kick")]
    assert [(e.file, e.skill) for e in read_manifest(tmp_path / "eval.yaml")] == [(one, "punch"), (two, "kick")]
    (tmp_path / "partial.yaml").write_text("motions:\n  - {file: m/gone.npz, skill: jump}\n"
                                           "  - {file: m/two.npz, skill: kick}\n")
    with pytest.raises(MotionFormatError, match=r"motions\[0\]\.file.*gone.npz not found"):
        read_manifest(tmp_path / "partial.yaml")
    assert read_manifest(tmp_path / "partial.yaml", skip_missing=True) == [ManifestEntry(two, "kick")]
    # JSON is YAML: both read a .json manifest too (the motion library used to take only .yaml/.yml)
    (tmp_path / "train.json").write_text('{"motions": [{"file": "m/one.npz", "skill": "punch"}, '
                                         '{"file": "m/two.npz", "skill": "kick"}]}')
    for spelling in ("train.yaml", "eval.yaml", "train.json"):
        assert [s.name for s in load_skills(tmp_path / spelling)] == MotionLib.load(tmp_path / spelling).skills
    assert MotionLib.load(tmp_path / "train.json").skills == ["punch", "kick"]
    (tmp_path / "bad.yaml").write_text("skills:\n  - {name: punch, motoin: m/one.npz}\n")
    for load in (load_skills, MotionLib.load):
        with pytest.raises(MotionFormatError, match=r"field 'skills\[0\]': expected \{motion: ..., name: ...\}"):
            load(tmp_path / "bad.yaml")


# ---------------------------------------------------------------- schedulers

def _sigma(p: float, n: int) -> float:
    return math.sqrt(p * (1 - p) / n)


@pytest.mark.parametrize("p", [0.0, 0.01, 0.2, 1.0])
def test_transition_rate_and_uniform_skill(p):
    n, M = 200_000, 5
    g = torch.Generator().manual_seed(3)
    cur = torch.randint(M, (n,), generator=g)
    switched, new = transition(cur, M, p, generator=g)
    assert switched.dtype == torch.bool and new.dtype == torch.long
    assert abs(switched.float().mean().item() - p) <= 5 * _sigma(p, n) + 1e-12
    assert torch.equal(new[~switched], cur[~switched])
    if p > 0:
        counts = torch.bincount(new[switched], minlength=M).float() / switched.sum()
        k = int(switched.sum())
        assert torch.all((counts - 1 / M).abs() <= 5 * _sigma(1 / M, k))


def test_transition_deterministic_by_seed():
    cur = torch.zeros(1000, dtype=torch.long)
    a = transition(cur, 4, 0.3, torch.Generator().manual_seed(7))
    b = transition(cur, 4, 0.3, torch.Generator().manual_seed(7))
    c = transition(cur, 4, 0.3, torch.Generator().manual_seed(8))
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert not torch.equal(a[0], c[0])
    with pytest.raises(RpgkitError, match="p_trans"):
        transition(cur, 4, 1.5)


@pytest.mark.parametrize("p,K", [(0.0, 4), (0.1, 5), (0.5, 1), (1.0, 10)])
def test_time_jump_statistics(p, K):
    n = 200_000
    k = time_jump(n, p, K, torch.Generator().manual_seed(11))
    assert k.dtype == torch.long and k.shape == (n,)
    assert int(k.min()) >= 1 and int(k.max()) <= K
    # P(k > 1) = p * (K - 1) / K; E[k] = 1 - p + p * (K + 1) / 2.
    q = p * (K - 1) / K
    assert abs((k > 1).float().mean().item() - q) <= 5 * _sigma(q, n) + 1e-12
    mean = 1 - p + p * (K + 1) / 2
    assert abs(k.double().mean().item() - mean) <= 0.02 * mean
    if p == 1.0:  # every size 1..K appears, uniformly
        counts = torch.bincount(k, minlength=K + 1)[1:].float() / n
        assert torch.all((counts - 1 / K).abs() <= 5 * _sigma(1 / K, n))


def test_time_jump_deterministic_by_seed():
    a = time_jump(500, 0.3, 6, torch.Generator().manual_seed(1))
    b = time_jump(500, 0.3, 6, torch.Generator().manual_seed(1))
    assert torch.equal(a, b)
    with pytest.raises(RpgkitError, match="K"):
        time_jump(5, 0.1, 0)


def test_real_clips_on_both_variants(rpgkit_data, tmp_path):
    from rpgkit.motionlib import export_motion, import_motion

    hooks = import_motion(rpgkit_data / "pbhc" / "Hooks_punch.pkl")
    export_motion(hooks, tmp_path / "hooks.csv")  # 29-DOF LAFAN-style csv, wrists at 0
    lib23 = MotionLib.load([rpgkit_data / "pbhc" / "Hooks_punch.pkl", tmp_path / "hooks.csv"])
    assert lib23.num_joints == 23 and lib23.skills == ["Hooks_punch", "hooks"]
    t = torch.linspace(0, 5.8, 50)
    a = lib23.query(torch.zeros(50, dtype=torch.long), t)
    b = lib23.query(torch.ones(50, dtype=torch.long), t)
    assert torch.allclose(a.body_pos, b.body_pos, atol=1e-5)
    assert a.contact[0].tolist() == [0.5, 0.5]  # the pkl's own contact_mask (PBHC pads with 0.5)
    assert set(b.contact.unique().tolist()) <= {0.0, 1.0}  # the csv has none: derived from the feet
    lib29 = MotionLib.load(rpgkit_data / "pbhc" / "Hooks_punch.pkl", robot="g1_29dof")
    c = lib29.query(torch.zeros(50, dtype=torch.long), t)
    assert c.joint_pos.shape == (50, 29)
    # the locked wrists do not move the tracked points (hands sit on the elbow frames)
    assert torch.allclose(c.body_pos, a.body_pos, atol=1e-5)
    assert lib23.lengths[0].item() == pytest.approx(174 / 30)


def test_manifest_expands_rpgkit_data(tmp_path, monkeypatch):
    from rpgkit.errors import MotionFormatError
    from rpgkit.motionlib import MotionLib
    from rpgkit.samples import punch_sample

    punch_sample().save(tmp_path / "data" / "p.npz")
    manifest = tmp_path / "m.yaml"
    manifest.write_text("motions:\n  - {file: \"${RPGKIT_DATA}/p.npz\", skill: punch}\n")
    monkeypatch.delenv("RPGKIT_DATA", raising=False)
    with pytest.raises(MotionFormatError, match=r"motions\[0\]\.file.*RPGKIT_DATA, which is not set"):
        MotionLib.load(manifest)
    monkeypatch.setenv("RPGKIT_DATA", str(tmp_path / "data"))
    lib = MotionLib.load(manifest)
    assert lib.num_motions == 1 and lib.skills == ["punch"]
