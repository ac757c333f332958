"""Interrupted work: one consistent multi-expert snapshot, resume checks it, orphan-free workers, Ctrl-C."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import torch
import yaml
from _train_helpers import SAMPLE, tiny_cfg, two_skill_lib
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.errors import RpgkitError
from rpgkit.safe_load import load_checkpoint
from rpgkit.train.runner import MultiExpertRunner, train_experts

REPO = Path(__file__).resolve().parents[1]


def _iterations(run: Path) -> list[int]:
    return [int(r["iteration"]) for r in csv.DictReader((run / "metrics.csv").open())]


def test_a_save_killed_halfway_resumes_from_the_last_whole_snapshot(tmp_path):
    cfg = tiny_cfg().replace(iterations=2, save_interval=1)
    run = tmp_path / "run"
    train_experts(two_skill_lib().motions, run, cfg)
    # what kill -9 during the save of iteration 3 leaves: the metrics row, one expert's new files, a temp file
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    with (run / "metrics.csv").open("a", newline="") as f:
        csv.DictWriter(f, fieldnames=list(rows[0])).writerow({**rows[-1], "iteration": 3})
    newer = {**load_checkpoint(run / "experts/punch/latest.pt"), "iteration": 3}
    torch.save(newer, run / "experts/punch/model_3.pt")
    torch.save(newer, run / "experts/punch/latest.pt")
    (run / "experts/punch_copy/.model_3.x1y2.tmp").write_bytes(b"")
    r = train_experts(two_skill_lib().motions, run, cfg.replace(iterations=1), resume=True)
    assert r.iteration == 3 and _iterations(run) == [1, 2, 3]  # from snapshot 2; no repeated row
    assert not list(run.rglob(".*.tmp"))
    state = load_checkpoint(run / "runner_state.pt")
    assert state["iteration"] == 3 and set(state["snapshot"]) == {"punch", "punch_copy"}
    for skill in ("punch", "punch_copy"):
        assert load_checkpoint(run / state["snapshot"][skill])["iteration"] == 3


def test_resume_refuses_a_mix_of_iterations(tmp_path):
    cfg = tiny_cfg().replace(iterations=1)
    run = tmp_path / "run"
    train_experts(two_skill_lib().motions, run, cfg, log=False)
    st = load_checkpoint(run / "runner_state.pt")
    st.pop("snapshot")  # a run saved by an older rpgkit: latest.pt files, no pointer
    torch.save(st, run / "runner_state.pt")
    ck = {**load_checkpoint(run / "experts/punch/latest.pt"), "iteration": 7}
    torch.save(ck, run / "experts/punch/latest.pt")
    with pytest.raises(RpgkitError, match=r"latest.pt holds iteration 7, the run state 1"):
        train_experts(two_skill_lib().motions, run, cfg, resume=True, log=False)


def test_ctrl_c_saves_and_prints_one_line(tmp_path, monkeypatch):
    real = MultiExpertRunner._write_row

    def interrupt_at_2(self, row):
        real(self, row)
        if self.iteration == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(MultiExpertRunner, "_write_row", interrupt_at_2)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({**tiny_cfg().to_dict(), "save_interval": 1000}))
    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["train", "experts", "--motions", str(SAMPLE), "--out", str(out), "--config",
                                   str(cfg), "--iterations", "50"])
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert res.exit_code == 130, res.output
    assert lines == [f"error: interrupted, saved iteration 2 in {out} (continue with --resume)"]
    assert load_checkpoint(out / "runner_state.pt")["iteration"] == 2 and _iterations(out) == [1, 2]


_ORPHANS = """
import os, sys, time
from concurrent.futures import ProcessPoolExecutor
from rpgkit.procs import die_with_parent

def job(path):
    open(path, "w").write(str(os.getpid()))
    time.sleep(120)

if __name__ == "__main__":
    pool = ProcessPoolExecutor(max_workers=2, initializer=die_with_parent)
    for i in range(2):
        pool.submit(job, os.path.join(sys.argv[1], f"w{i}"))
    time.sleep(120)
"""


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_die_with_their_parent(tmp_path):
    script = tmp_path / "pool.py"
    script.write_text(textwrap.dedent(_ORPHANS))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    parent = subprocess.Popen([sys.executable, str(script), str(tmp_path)], env=env)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not all((tmp_path / f"w{i}").is_file() for i in range(2)):
            time.sleep(0.1)
        pids = [int((tmp_path / f"w{i}").read_text()) for i in range(2)]
        assert all(_running(p) for p in pids)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.time() + 10
        while time.time() < deadline and any(_running(p) for p in pids):
            time.sleep(0.1)
        assert not any(_running(p) for p in pids), "pool workers outlived their killed parent"
    finally:
        parent.kill()


def test_a_committed_snapshot_resumes_from_latest_pt(tmp_path):
    # what a clone of the repository holds: runner_state.pt names model_<it>.pt (git ignores those), latest.pt is there
    cfg = tiny_cfg().replace(iterations=2, save_interval=1)
    run = tmp_path / "run"
    train_experts(two_skill_lib().motions, run, cfg, log=False)
    for f in run.rglob("model_*.pt"):
        f.unlink()
    r = train_experts(two_skill_lib().motions, run, cfg.replace(iterations=1), resume=True, log=False)
    assert r.iteration == 3 and _iterations(run) == [1, 2, 3]


def test_sigterm_saves_a_background_run_that_ignores_sigint(tmp_path):
    """``kill`` (SIGTERM) of a training job started in the background, where SIGINT is ignored, saves the last
    finished iteration like Ctrl-C does, and the run resumes from it."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({**tiny_cfg().to_dict(), "save_interval": 1000}))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "rpgkit", "train", "experts", "--motions", str(SAMPLE), "--out", str(out),
           "--config", str(cfg), "--iterations", "100000"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    # as `cmd &` in a script: SIGINT ignored (the shell's trap is inherited through exec)
    proc = subprocess.Popen(["sh", "-c", 'trap "" INT; exec "$@"', "sh", *cmd], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and len(_iterations(out) if (out / "metrics.csv").is_file() else []) < 2:
            time.sleep(0.5)
        assert (out / "metrics.csv").is_file(), "the run never finished an iteration"
        proc.send_signal(signal.SIGTERM)
        output, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, output
    saved = load_checkpoint(out / "runner_state.pt")["iteration"]
    assert saved >= 2 and f"error: interrupted, saved iteration {saved} in {out}" in output
    assert _iterations(out)[-1] == saved  # no metrics row beyond the snapshot
    res = CliRunner().invoke(app, ["train", "experts", "--motions", str(SAMPLE), "--out", str(out), "--resume",
                                   "--iterations", "1"])
    assert res.exit_code == 0, res.output
    assert load_checkpoint(out / "runner_state.pt")["iteration"] == saved + 1
