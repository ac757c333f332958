"""Checkpoints are read with torch's weights-only unpickler: hostile files are refused before any code runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from _hostile import hostile_checkpoint
from _train_helpers import SAMPLE, tiny_cfg
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.errors import RpgkitError
from rpgkit.safe_load import UnsafeCheckpointError, load_checkpoint

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _refused(res, path: Path, marker: Path) -> None:
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2, res.output
    assert len(lines) == 1 and "refusing to load" in lines[0] and str(path) in lines[0], res.output
    assert not marker.exists(), "the checkpoint's payload ran"


def test_committed_checkpoints_still_load():
    files = [*REPO.glob("runs/*/**/policy.pt"), *REPO.glob("datasets/policies/*.pt")]
    assert len(files) >= 10  # the committed experts, gate and stand policy
    for f in files:
        d = load_checkpoint(f)
        assert "kind" in d or "actor_state_dict" in d, f


def test_hostile_and_broken_files_are_refused(tmp_path):
    marker = tmp_path / "MARKER"
    with pytest.raises(UnsafeCheckpointError, match="posix.system|os.system"):
        load_checkpoint(hostile_checkpoint(tmp_path / "h.pt", marker))
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(RpgkitError, match="not a readable torch checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(RpgkitError, match="holds a list"):
        load_checkpoint(tmp_path / "list.pt")
    torch.save({"a": np.array([None, "x"], dtype=object)}, tmp_path / "obj.pt")
    with pytest.raises(UnsafeCheckpointError, match="ObjectDType"):
        load_checkpoint(tmp_path / "obj.pt")
    with pytest.raises(RpgkitError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")
    assert not marker.exists()
    # numeric numpy arrays (older gated bundles store their clips so) load
    torch.save({"a": np.arange(3.0, dtype=np.float32)}, tmp_path / "np.pt")
    np.testing.assert_array_equal(load_checkpoint(tmp_path / "np.pt")["a"], [0, 1, 2])


def test_eval_method_refuses_a_hostile_checkpoint(tmp_path):
    bad, marker = hostile_checkpoint(tmp_path / "x.pt", tmp_path / "M"), tmp_path / "M"
    res = runner.invoke(app, ["eval", "--method", f"x={bad}", "--motions", str(SAMPLE), "--n", "1"])
    _refused(res, bad, marker)


def test_deploy_sim_and_export_refuse_a_hostile_checkpoint(tmp_path):
    bad, marker = hostile_checkpoint(tmp_path / "x.pt", tmp_path / "M"), tmp_path / "M"
    _refused(runner.invoke(app, ["deploy", "sim", "--policy", str(bad), "--duration", "0.1"]), bad, marker)
    out = tmp_path / "x.onnx"
    _refused(runner.invoke(app, ["deploy", "export", str(bad), "-o", str(out)]), bad, marker)
    assert not out.exists()
    run = tmp_path / "run"
    gate = hostile_checkpoint(run / "gating" / "latest.pt", marker)
    _refused(runner.invoke(app, ["deploy", "export", str(run), "-o", str(out)]), gate, marker)
    _refused(runner.invoke(app, ["deploy", "sim", "--policy", str(run), "--duration", "0.1"]), gate, marker)


def _train(out: Path, *extra: str):
    cfg = tmp = out.parent / f"{out.name}.yaml"
    d = tiny_cfg().to_dict()
    d.update(iterations=1)
    tmp.write_text(yaml.safe_dump(d))
    # a resumed run reads its own config.yaml (--config with --resume is refused)
    opts = ["--iterations", "1"] if "--resume" in extra else ["--config", str(cfg)]
    return runner.invoke(app, ["train", "experts", "--motions", str(SAMPLE), "--out", str(out), *opts, *extra])


def test_train_refuses_hostile_init_from_and_resume_state(tmp_path):
    marker = tmp_path / "M"
    bad = hostile_checkpoint(tmp_path / "init.pt", marker)
    cfg = tmp_path / "init.yaml"
    cfg.write_text(yaml.safe_dump({**tiny_cfg().to_dict(), "init_from": str(bad)}))
    res = runner.invoke(app, ["train", "experts", "--motions", str(SAMPLE), "--out", str(tmp_path / "a"),
                              "--config", str(cfg)])
    _refused(res, bad, marker)
    run = tmp_path / "run"
    assert _train(run).exit_code == 0
    state = run / "runner_state.pt"
    good = state.read_bytes()
    hostile_checkpoint(state, marker)
    _refused(_train(run, "--resume"), state, marker)
    state.write_bytes(good)
    named = hostile_checkpoint(run / "experts" / "punch" / "model_1.pt", marker)  # the file the snapshot names
    _refused(_train(run, "--resume"), named, marker)
    latest = hostile_checkpoint(run / "experts" / "punch" / "latest.pt", marker)  # what gating and deploy read
    gate = tmp_path / "gate"
    res = runner.invoke(app, ["train", "gating", "--experts", str(run), "--out", str(gate), "--iterations", "1",
                              "--num-envs", "2"])
    _refused(res, latest, marker)
