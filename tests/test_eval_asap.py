"""The ASAP/HumanoidVerse adapter: the 380-value observation layout, policy loading, and ASAP's released
experts tracking their own clips in our sim2sim runner without falling (the model/PD/obs check)."""

from __future__ import annotations

import numpy as np
import pytest

from rpgkit.errors import RpgkitError
from rpgkit.eval.metrics import tracking_metrics
from rpgkit.eval.sim2sim import Sim2SimConfig, Sim2SimRunner
from rpgkit.motionlib.ground import grounded
from rpgkit.policy.asap import ASAP_OBS_DIM, AsapObsConventions, AsapObservation, AsapTrackingPolicy
from rpgkit.policy.interface import PolicyInput, ReferenceHoldPolicy, ZeroActionPolicy
from rpgkit.policy.loader import load_policy
from rpgkit.robot import load_robot
from rpgkit.tracking.reference import ReferenceClip, load_reference

PAIRS = {
    "kick": ("mimic_kick_level1.onnx", "0-motions_raw_tairantestbed_smpl_video_kick_level1_filter_amass.pkl"),
    "jump_forward": ("mimic_jump_forward_level1.onnx",
                     "0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl"),
}


def _input(step: int, default: np.ndarray) -> PolicyInput:
    """Every term filled with a value that encodes the term and the step."""
    J = default.size
    return PolicyInput(
        time=0.0, skill=0, joint_pos=default + 10 + step, joint_vel=np.full(J, 20.0 + step),
        root_pos=np.zeros(3), root_quat=np.array([1.0, 0, 0, 0]), root_lin_vel_b=np.zeros(3),
        root_ang_vel_b=np.full(3, 40.0 + step), projected_gravity=np.full(3, 50.0 + step),
        last_action=np.full(J, 1.0 + step),
    )


def test_observation_layout_is_sorted_terms_with_newest_first_history():
    default = load_robot("g1_23dof", default_pose="asap").default_joint_pos
    ob = AsapObservation(default)
    ob.build(_input(0, default), phase=0.5)
    ob.build(_input(1, default), phase=0.6)
    obs = ob.build(_input(2, default), phase=0.7)
    assert obs.shape == (ASAP_OBS_DIM,) == (380,)
    np.testing.assert_allclose(obs[0:23], 3.0)  # actions (last action of step 2)
    np.testing.assert_allclose(obs[23:26], 0.25 * 42.0)  # base_ang_vel x 0.25
    np.testing.assert_allclose(obs[26:49], 12.0)  # dof_pos - default
    np.testing.assert_allclose(obs[49:72], 0.05 * 22.0)  # dof_vel x 0.05
    hist = obs[72:376]
    np.testing.assert_allclose(hist[0:23], 2.0)  # history actions: t-1 first
    np.testing.assert_allclose(hist[23:46], 1.0)  # then t-2
    np.testing.assert_allclose(hist[46:92], 0.0)  # t-3, t-4 not seen yet
    np.testing.assert_allclose(hist[92:95], 0.25 * 41.0)  # history base_ang_vel, t-1
    np.testing.assert_allclose(hist[104:127], 11.0)  # history dof_pos, t-1 (after 4 x 3 ang vel)
    np.testing.assert_allclose(hist[196:219], 0.05 * 21.0)  # history dof_vel, t-1
    np.testing.assert_allclose(hist[288:291], 51.0)  # history projected_gravity, t-1
    np.testing.assert_allclose(hist[300:304], [0.6, 0.5, 0.0, 0.0])  # history phase
    np.testing.assert_allclose(obs[376:379], 52.0)  # projected_gravity
    assert obs[379] == pytest.approx(0.7)  # ref_motion_phase
    ob.reset()
    assert np.all(ob.build(_input(0, default), 0.0)[72:376] == 0.0)


def test_conventions_change_the_layout():
    default = np.zeros(23)
    newest = AsapObservation(default)
    oldest = AsapObservation(default, AsapObsConventions(history_newest_first=False))
    for k in range(3):
        a, b = newest.build(_input(k, default), 0.1), oldest.build(_input(k, default), 0.1)
    np.testing.assert_allclose(a[72:95], np.r_[np.full(23, 2.0)])
    np.testing.assert_allclose(b[72 + 69:72 + 92], np.full(23, 2.0))  # newest entry last
    unsorted = AsapObservation(default, AsapObsConventions(sorted_terms=False)).build(_input(0, default), 0.1)
    np.testing.assert_allclose(unsorted[0:3], 0.25 * 40.0)  # base_ang_vel first in config order


def test_load_policy_dispatch_and_errors(tmp_path):
    assert isinstance(load_policy("zero"), ZeroActionPolicy)
    assert isinstance(load_policy("hold"), ReferenceHoldPolicy)
    with pytest.raises(RpgkitError, match="not found.*zero"):
        load_policy(str(tmp_path / "missing.onnx"))
    bad = tmp_path / "policy.txt"
    bad.write_text("x")
    with pytest.raises(RpgkitError, match="unsupported file type"):
        load_policy(str(bad))
    with pytest.raises(RpgkitError, match="asap: expects an .onnx"):
        load_policy(f"asap:{bad}")


def test_asap_onnx_without_metadata_loads_as_asap(rpgkit_data):
    path = rpgkit_data / "asap/policies" / PAIRS["kick"][0]
    for spec in (str(path), f"asap:{path}"):
        p = load_policy(spec)
        assert isinstance(p, AsapTrackingPolicy)
        assert p.control.action_scale == 0.25 and p.control.control_dt == 0.02
        robot = load_robot("g1_23dof", gains="asap", default_pose="asap")
        np.testing.assert_allclose(p.control.kp, robot.kp)
        np.testing.assert_allclose(p.control.default_joint_pos[15:], 0.0)  # ASAP arms at 0
    with pytest.raises(RpgkitError, match="380"):
        AsapTrackingPolicy(rpgkit_data / "asap/policies/dec_loco_g1_29dof.onnx")


@pytest.mark.parametrize("skill", list(PAIRS))
def test_asap_expert_tracks_its_clip_without_falling(rpgkit_data, skill):
    """The compatibility check of robot model + PD loop + observation: ASAP's expert finishes its clip."""
    onnx, clip_file = PAIRS[skill]
    # Grounded as `rpgkit eval` grounds it (the clips float 4.3 / 6.8 cm on this G1).
    clip = ReferenceClip(grounded(load_reference(rpgkit_data / "asap/g1" / clip_file)))
    runner = Sim2SimRunner([clip], Sim2SimConfig(sim_dt=0.001))
    r = runner.run(AsapTrackingPolicy(rpgkit_data / "asap/policies" / onnx))
    assert not r.fell
    assert r.time[-1] == pytest.approx(clip.duration, abs=0.02)
    m = tracking_metrics(r)
    print(skill, {k: v if v is None else round(v, 3) for k, v in m.items()})
    # Table I success: it finished the clip and kept the reference (torso/end-effector error's 0.5 s
    # mean <= 0.35 m; measured 0.15 m kick, 0.12 m jump).
    assert m["success"] == 1.0 and m["lost_tracking"] == 0.0
    # ASAP's own metric on these rollouts (anchors/training.md §11): 63-67 mm global, 43-47 mm root-relative
    # (measured here 66.6 / 46.8 kick, 63.0 / 42.6 jump; ungrounded clips would add ~30 mm global).
    assert 55.0 < m["E_gmpbpe"] < 75.0 and 35.0 < m["E_mpbpe"] < 55.0
    # Not tracking perfectly (see benchmarks/results/eval_asap_tracking.md), but following the clip:
    assert m["E_rootpe"] < 0.25 and m["E_rootre"] < 35.0
    # The joints the clip moves most follow it in time (measured: mean r = 0.75 for both clips) ...
    moving = np.argsort(-np.ptp(r.ref_joint_pos, axis=0))[:6]
    corr = [np.corrcoef(r.joint_pos[:, j], r.ref_joint_pos[:, j])[0, 1] for j in moving]
    assert np.mean(corr) > 0.6
    # ... and the pelvis travels with the clip (the jump covers 0.45 m, the robot ~0.35 m).
    ref_travel = np.linalg.norm(r.ref_root_pos[-1, :2] - r.ref_root_pos[0, :2])
    travel = np.linalg.norm(r.root_pos[-1, :2] - r.root_pos[0, :2])
    assert abs(travel - ref_travel) < 0.5 * ref_travel + 0.05


@pytest.mark.parametrize("variant", ["config term order", "torso IMU"])
def test_wrong_conventions_make_the_asap_expert_fall(rpgkit_data, variant):
    """Negative controls: the check above can fail. The config-order layout (ASAP issue #23) and a
    torso-mounted IMU as the base frame both make the kick expert fall."""
    onnx, clip_file = PAIRS["kick"]
    clip = ReferenceClip(load_reference(rpgkit_data / "asap/g1" / clip_file))
    conv = AsapObsConventions(sorted_terms=False) if variant == "config term order" else AsapObsConventions()
    cfg = Sim2SimConfig(imu_body="torso_link") if variant == "torso IMU" else Sim2SimConfig()
    policy = AsapTrackingPolicy(rpgkit_data / "asap/policies" / onnx, conv)
    assert Sim2SimRunner([clip], cfg).run(policy).fell


@pytest.mark.slow
def test_cli_prints_all_tables_for_the_asap_pair(rpgkit_data, tmp_path):
    """``rpgkit eval`` end to end on the real pair: hard switching between ASAP's two experts."""
    import json

    from typer.testing import CliRunner

    from rpgkit.cli import app

    manifest = tmp_path / "asap.yaml"
    manifest.write_text("motions:\n" + "".join(
        f"  - {{file: {rpgkit_data / 'asap/g1' / clip}, skill: {skill}}}\n" for skill, (_, clip) in PAIRS.items()))
    policies = ",".join(f"asap:{rpgkit_data / 'asap/policies' / onnx}" for onnx, _ in PAIRS.values())
    res = CliRunner().invoke(app, ["eval", "--method", f"baseline={policies}", "--motions", str(manifest),
                                   "--table", "all", "--n", "2", "--workers", "1", "--json", str(tmp_path / "r.json")])
    assert res.exit_code == 0, res.output
    assert "Table I" in res.output and "Table III" in res.output
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["tracking"]["baseline"]["kick"]["success"] == 1.0
    assert r["tracking"]["baseline"]["jump_forward"]["success"] == 1.0
    for a in PAIRS:
        for b in PAIRS:
            assert 0.0 <= r["success"]["baseline"][a][b] <= 1.0
            assert r["smoothness"]["baseline"][a][b] is None or r["smoothness"]["baseline"][a][b] > 0
    assert not (tmp_path / "r.partial.json").exists()
