"""``rpgkit video --landmarks``: the cache is used only when it is consistent, and an interrupted run
(Ctrl-C, kill -9 of a real subprocess) leaves a cache that the same command resumes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.errors import MotionFormatError
from rpgkit.human import load_human_clip
from rpgkit.video import FrameRange, LandmarkTrack, VideoReader, load_landmarks
from rpgkit.video.cache import CacheKey, LandmarkCache, Resume
from rpgkit.video.tracker import SubjectTracker

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _avi(path: Path, n: int = 20, size=(64, 48)) -> Path:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, size)
    for i in range(n):
        w.write(np.full((size[1], size[0], 3), 10 * i, np.uint8))
    w.release()
    return path


def _track(n: int, size=(64, 48), subject: str = "auto", first: int = 0) -> LandmarkTrack:
    rng = np.random.default_rng(n)
    return LandmarkTrack(rng.uniform(0, 40, (n, 33, 2)), rng.normal(0, 0.3, (n, 33, 3)), np.ones((n, 33)),
                         np.ones(n, bool), np.arange(first, first + n), 10.0, size, "mediapipe", np.ones((n, 4)),
                         subject)


def _state() -> dict[str, np.ndarray]:
    return {k: np.ones(shape) for k, shape in SubjectTracker.state_shapes().items()}


@pytest.fixture
def cache(tmp_path):
    reader = VideoReader(_avi(tmp_path / "v.avi"), FrameRange(0, 20))
    return LandmarkCache(tmp_path / "lm.npz", reader, CacheKey.of(reader, "mediapipe", "auto"))


def test_a_finished_cache_is_reused_and_an_unfinished_one_resumed(cache):
    assert cache.read() is None
    cache.save(_track(20), complete=True)
    got = cache.read()
    assert isinstance(got, LandmarkTrack) and got.num_frames == 20
    cache.save(_track(7), complete=False, tracker=_state(), selection=(0, 0, 1))
    got = cache.read()
    assert isinstance(got, Resume) and got.frames == 7 and got.tracker["box"].shape == (4,)
    assert len(got.samples()) == 7 and got.samples()[3] is not None


def test_a_cache_for_anything_else_is_not_used(cache, tmp_path):
    cache.save(_track(7), complete=False, tracker=_state(), selection=(0, 0, 1))
    reader = cache.reader
    for key in (CacheKey.of(reader, "mediapipe", "largest"), CacheKey.of(reader, "onnx(model=a.onnx)", "auto")):
        assert LandmarkCache(cache.path, reader, key).read() is None
    other = VideoReader(_avi(tmp_path / "w.avi", n=20, size=(64, 48)), FrameRange(0, 20))
    with open(other.info.path, "ab") as f:  # same frames, another file (size differs)
        f.write(b"\0" * 16)
    assert LandmarkCache(cache.path, other, CacheKey.of(other, "mediapipe", "auto")).read() is None
    cache.save(_track(7, first=3), complete=False, tracker=_state(), selection=(0, 0, 1))
    assert cache.read() is None  # its frames are not the first frames of the run
    cache.save(_track(7, size=(48, 64)), complete=False, tracker=_state(), selection=(0, 0, 1))
    assert cache.read() is None
    cache.save(_track(7), complete=False)  # unfinished and tracked, but no tracker state: cannot resume
    assert cache.read() is None
    cache.save(_track(9), complete=True)  # "finished" with frames missing
    assert cache.read() is None
    cache.save(_track(20), complete=False)  # killed after the last frame, before the finished save
    assert isinstance(cache.read(), LandmarkTrack)


def test_a_file_that_is_not_a_landmark_cache_is_refused_and_kept(cache):
    cache.path.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(MotionFormatError, match="lm.npz.*not a readable .npz"):
        cache.read()
    np.savez(cache.path, poses=np.zeros((3, 72)))
    with pytest.raises(MotionFormatError, match="missing"):
        cache.read()
    assert "poses" in np.load(cache.path).files


def test_temp_files_of_a_killed_save_are_removed(cache):
    left = cache.path.parent / ".lm.k9x_2abc.npz"  # what kill -9 during a save leaves (atomic.PendingFile)
    left.write_bytes(b"")
    other = cache.path.parent / ".lm.notours.npz"
    other.write_bytes(b"")
    cache.save(_track(20), complete=True)
    assert isinstance(cache.read(), LandmarkTrack)
    assert not left.exists() and other.exists()


# --- real interruptions of a real run ------------------------------------------------------------------

_CHILD = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # even where the test runner ignores SIGINT
import rpgkit.video.cache
rpgkit.video.cache.CHECKPOINT_S = 0.0  # save after every frame, so the test can stop it anywhere
from rpgkit.cli import app
sys.argv = ["rpgkit", *sys.argv[1:]]
app()
"""


def _start(args: list[str], tmp_path: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-c", _CHILD, *args], env=env, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path)


def _wait_for_frames(lm: Path, proc: subprocess.Popen, n: int, timeout: float = 240.0) -> int:
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if lm.is_file():
            try:
                done = load_landmarks(lm).num_frames
            except MotionFormatError:  # never: every write is a rename of a whole file
                raise
            if done >= n:
                return done
        time.sleep(0.05)
    raise AssertionError(f"the run did not save {n} frames in time (exit {proc.poll()})")


@pytest.mark.slow
def test_ctrl_c_and_kill_9_leave_a_cache_that_the_same_command_resumes(rpgkit_data, tmp_path):
    taiji = rpgkit_data / "video" / "taiji.mp4"
    lm, out = tmp_path / "lm.npz", tmp_path / "clip.npz"
    args = ["video", str(taiji), "--end", "80", "--landmarks", str(lm), "-o", str(out)]

    proc = _start(args, tmp_path)  # Ctrl-C: saved, one line, exit 130
    _wait_for_frames(lm, proc, 10)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert proc.returncode == 130, err
    saved = load_landmarks(lm).num_frames
    assert lines == [f"error: interrupted, saved the landmarks of the first {saved} of 80 frames in {lm} "
                     "(run the same command again to resume)"], err
    assert 10 <= saved < 80 and not out.exists()

    proc = _start(args, tmp_path)  # kill -9 a run that resumed it: whatever is left is a whole cache
    _wait_for_frames(lm, proc, saved + 10)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    part = load_landmarks(lm)
    z = np.load(lm)
    assert not bool(z["cache_complete"]) and saved + 10 <= part.num_frames < 80
    assert part.frame_index.tolist() == list(range(part.num_frames)) and part.detected.all()
    assert not out.exists()

    res = runner.invoke(app, args)  # the same command again finishes it
    assert res.exit_code == 0, res.output
    assert f"resumed after frame {part.num_frames} of an interrupted run" in " ".join(res.output.split())
    full = load_landmarks(lm)
    assert full.num_frames == 80 and bool(np.load(lm)["cache_complete"]) and full.detected.mean() > 0.95
    np.testing.assert_array_equal(full.image_xy[: part.num_frames], part.image_xy)  # kept, not recomputed
    assert load_human_clip(out).num_frames == 80
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp file left
    res = runner.invoke(app, args)
    assert res.exit_code == 0 and "(landmarks reused)" in res.output
