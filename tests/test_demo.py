"""`rpgkit demo --quick` runs the whole pipeline on the project's own samples (no third-party data)."""

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_demo_quick_end_to_end(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, "-m", "rpgkit", "demo", "--quick", "--no-video", "--out", str(out)],
                          capture_output=True, text=True, timeout=1200, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["pd_playback"]["fell"] is False and s["pd_playback"]["mujoco_warnings"] == 0
    assert s["video_to_clip"]["detected_frac"] == 1.0
    assert s["video_to_clip"]["joint_err_vs_truth_mm"] < 200  # mannequin video: MediaPipe + fitting, aligned
    assert s["retarget"]["foot_slide_frac"] <= 0.02 and s["retarget"]["penetration_frac"] == 0.0
    assert s["retarget"]["pos_err_mean_mm"] < 30
    assert set(s["eval"]["tracking"]) == {"punch", "video_punch"}
    # The committed experts (runs/rpg_p13_1100): quick mode evaluates the clip that ships with the project.
    trained = s["trained_experts"]["skills"]
    assert set(trained) == {"sword"}
    sword = trained["sword"]
    # The committed sword expert (phase 13, iteration 1100) tracks its clip to the end and plays it in deploy,
    # over ASAP's dec_loco as the stance (the data fixture has it; rpgkit's `stand` drops a moving robot).
    assert sword["done"] and not sword["fell"] and sword["E_gmpbpe_mm"] < 120.0
    assert s["trained_deploy"]["skills"] == ["sword"] and s["trained_deploy"]["falls"] == 0
    assert s["trained_deploy"]["locomotion"] == "dec_loco_g1_29dof.onnx"
    # The committed gate (runs/rpg_gate, over runs/rpg_p13_1100's experts) does the same skill in eval and in deploy.
    gate = s["trained_gate"]
    assert gate["skills"]["sword"]["done"] and gate["skills"]["sword"]["E_gmpbpe_mm"] < 120.0
    assert gate["falls"] == 0 and gate["locomotion"] == "dec_loco_g1_29dof.onnx"
    for name in ("punch.npz", "human_punch.mp4", "human_punch_clip.npz", "punch_from_video.npz", "tables.md",
                 "deploy.json", "punch_expert.onnx", "run/metrics.csv"):
        assert (out / name).is_file(), name
