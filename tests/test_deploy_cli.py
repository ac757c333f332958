"""``rpgkit deploy export | sim | robot`` and ``rpgkit train gating`` end to end."""

from __future__ import annotations

import ast
import json
from dataclasses import replace
from pathlib import Path

import onnx
import pytest
import torch
from test_gating_policy import SKILLS, expert_checkpoint
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.motionlib import load_motion
from rpgkit.policy.checkpoint import ExpertPolicy
from rpgkit.policy.gating import GatedPolicy, save_gated_bundle

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _text(res) -> str:
    """The output with rich's line wrapping undone."""
    return " ".join(res.output.split())


@pytest.fixture(scope="module")
def gating_run(tmp_path_factory, robot23):
    run = tmp_path_factory.mktemp("gating_run")
    punch = load_motion(REPO / "datasets/samples/punch_keyframed.npz")
    ckpts = [expert_checkpoint(s, i, robot23) for i, s in enumerate(SKILLS)]
    save_gated_bundle(
        run / "gating" / "latest.pt",
        GatedPolicy([ExpertPolicy(c) for c in ckpts]),
        ckpts,
        [replace(punch, skill=s) for s in SKILLS],
    )
    return run


def test_export_gated_run(gating_run, tmp_path):
    out = tmp_path / "policy.onnx"
    res = runner.invoke(app, ["deploy", "export", str(gating_run), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "gated policy, 719 observations -> 23 actions" in _text(res) and "max |diff|" in _text(res)
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert props["skills"] == ",".join(SKILLS) and props["observation_names"].endswith("task_onehot")
    bad = runner.invoke(app, ["deploy", "export", str(tmp_path), "-o", str(out)])
    assert bad.exit_code == 2 and "no gating/latest.pt" in _text(bad)


def test_export_expert_of_a_run(tmp_path, robot23):
    (tmp_path / "experts" / "kick").mkdir(parents=True)
    torch.save(expert_checkpoint("kick", 0, robot23), tmp_path / "experts" / "kick" / "latest.pt")
    out = tmp_path / "kick.onnx"
    res = runner.invoke(app, ["deploy", "export", str(tmp_path), "--skill", "kick", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "expert policy, 715 observations" in _text(res)
    bad = runner.invoke(app, ["deploy", "export", str(tmp_path), "--skill", "punch", "-o", str(out)])
    assert bad.exit_code == 2 and "valid expert" in _text(bad) and "kick" in _text(bad)


def test_train_gating_cli_errors(tmp_path):
    res = runner.invoke(app, ["train", "gating", "--experts", str(tmp_path), "--out", str(tmp_path / "g")])
    assert res.exit_code == 2 and "no config.yaml" in _text(res)


def _asap_manifest(rpgkit_data, tmp_path) -> Path:
    g1, pol = rpgkit_data / "asap/g1", rpgkit_data / "asap/policies"
    m = tmp_path / "skills.yaml"
    m.write_text(
        "skills:\n"
        f"  - {{name: jump, motion: {g1}/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl,"
        f" policy: 'asap:{pol}/mimic_jump_forward_level1.onnx'}}\n"
    )
    return m


def test_deploy_sim_with_report_and_plot(rpgkit_data, tmp_path):
    script = tmp_path / "s.yaml"
    script.write_text(
        "duration: 4.0\nevents:\n  - {at: 0.0, stand: true}\n  - {at: 0.5, hold: jump}\n  - {at: 2.0, release: true}\n"
    )
    report, plot = tmp_path / "r.json", tmp_path / "p.png"
    res = runner.invoke(
        app,
        [
            "deploy",
            "sim",
            "--policy",
            str(_asap_manifest(rpgkit_data, tmp_path)),
            "--locomotion",
            str(rpgkit_data / "asap/policies/dec_loco_g1_29dof.onnx"),
            "--script",
            str(script),
            "--report",
            str(report),
            "--plot",
            str(plot),
            "--no-viewer",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "falls: 0" in _text(res) and "locomotion -> jump" in _text(res)
    rep = json.loads(report.read_text())
    assert rep["falls"] == 0 and [s["to"] for s in rep["switches"]] == ["jump", "locomotion"]
    assert plot.stat().st_size > 5000
    bad = runner.invoke(
        app,
        [
            "deploy",
            "sim",
            "--policy",
            str(_asap_manifest(rpgkit_data, tmp_path)),
            "--locomotion",
            str(rpgkit_data / "asap/policies/dec_loco_g1_29dof.onnx"),
        ],
    )
    assert bad.exit_code == 2 and "exactly one command source" in _text(bad)


def test_deploy_robot_dry_run(rpgkit_data, tmp_path):
    script = tmp_path / "s.yaml"
    script.write_text("duration: 0.3\nevents:\n  - {at: 0.0, stand: true}\n  - {at: 0.1, hold: jump}\n")
    res = runner.invoke(
        app,
        [
            "deploy",
            "robot",
            "--policy",
            str(_asap_manifest(rpgkit_data, tmp_path)),
            "--locomotion",
            str(rpgkit_data / "asap/policies/dec_loco_g1_29dof.onnx"),
            "--script",
            str(script),
            "--dry-run",
        ],
    )
    assert res.exit_code == 0, res.output
    # The dry run keeps wall-clock time, as on the robot: 0.3 s at 50 Hz x 10 bridge steps = 150 steps, all
    # active; only on a machine too busy to run the pipeline in real time may the command watchdog latch
    # damping (said, with its reason), and nothing else.
    text = _text(res)
    seen = ast.literal_eval(text.split("bridge steps per mode ")[1].split("}")[0] + "}")
    assert sum(seen.values()) == 150 and seen.get("active", 0) > 0
    if set(seen) != {"active"}:
        assert set(seen) == {"active", "damping"} and "latched damping: commands stopped" in text, text
