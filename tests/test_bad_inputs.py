"""Every command against a corpus of bad and hostile inputs (built at test time by tests/_corpus.py).

Each case must end with exit code 2 and one line naming the file or option; no output is left, the
inputs are unchanged and no payload ran. The corpus covers the classes of issue 14: hostile
checkpoints, outputs that would destroy inputs, tracebacks, bad configs/options, garbage accepted
silently and a full disk / read-only folder.
"""

from __future__ import annotations

import errno
import hashlib
import os
from pathlib import Path

import pytest
from _corpus import build_corpus, disk_cases, plain_pickles
from typer.testing import CliRunner

from rpgkit.cli import app

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _tree(*folders: Path) -> dict[str, str]:
    """Path -> sha256 of every file below ``folders`` (what must stay unchanged)."""
    out = {}
    for folder in folders:
        for f in sorted(folder.rglob("*")):
            if f.is_file():
                out[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus")
    marker = root / "MARKER"
    cases = build_corpus(root, marker)
    return root, marker, cases


def _assert_refused(res, case) -> None:
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2, f"{case.name}: exit {res.exit_code}\n{res.output}\n{res.exception!r}"
    assert len(lines) == 1 and lines[0].startswith("error: "), f"{case.name}: {res.output}"
    assert case.names in lines[0], f"{case.name}: {lines[0]!r} does not name {case.names}"


def test_corpus(corpus):
    root, marker, cases = corpus
    watched = (root / "in", root / "own", REPO / "runs" / "rpg_fight" / "experts")
    before = _tree(*watched)
    kinds: dict[str, int] = {}
    failures = []
    for case in cases:
        out_before = sorted(p.name for p in (root / "out").rglob("*")) if (root / "out").exists() else []
        res = runner.invoke(app, case.argv)
        try:
            _assert_refused(res, case)
            left = [p for p in case.outputs if p.exists()]
            assert not left, f"{case.name}: output left behind: {left}"
            out_after = sorted(p.name for p in (root / "out").rglob("*")) if (root / "out").exists() else []
            assert out_after == out_before, f"{case.name}: new files {set(out_after) - set(out_before)}"
            assert not marker.exists(), f"{case.name}: the payload ran"
        except AssertionError as exc:
            failures.append(str(exc))
        kinds[case.kind] = kinds.get(case.kind, 0) + 1
    assert not failures, "\n".join(failures)
    assert _tree(*watched) == before, "an input changed"
    assert len(cases) >= 120 and set(kinds) == {"checkpoint", "output", "traceback", "config", "garbage"}


def _disk_fault(monkeypatch, err: int) -> None:
    """Every rename of a finished temp file onto its output fails with ``err`` (disk full, read-only)."""
    real = os.replace

    def fail(src, dst, *a, **kw):
        if str(dst).endswith((".pt", ".npz", ".csv", ".pkl", ".png", ".yaml", ".json", ".mp4")):
            raise OSError(err, os.strerror(err), str(dst))
        return real(src, dst, *a, **kw)

    monkeypatch.setattr(os, "replace", fail)


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS])
def test_full_disk_and_read_only_folder(tmp_path, monkeypatch, err):
    cases = disk_cases(tmp_path)
    _disk_fault(monkeypatch, err)
    for case in cases:
        res = runner.invoke(app, case.argv)
        lines = [ln for ln in res.output.splitlines() if ln.strip() and ln.startswith("error:")]
        assert res.exit_code == 2 and len(lines) == 1, f"{case.name}: {res.output}\n{res.exception!r}"
        assert os.strerror(err) in lines[0] and case.names in lines[0], lines[0]
        for p in case.outputs:
            assert not p.exists(), f"{case.name}: {p} left"
        temps = [p for p in (tmp_path / "disk_out").rglob(".*") if p.is_file()]
        assert not temps, f"{case.name}: temp files left {temps}"


def test_unwritable_folder_is_refused_before_work(tmp_path, monkeypatch):
    """(The tests run as root, for whom every folder is writable: os.access is made to say no.)"""
    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if Path(p) == ro else real(p, mode, **kw))
    res = runner.invoke(app, ["motion", "convert", str(REPO / "datasets/samples/punch_keyframed.npz"),
                              str(ro / "x.npz")])
    assert res.exit_code == 2 and "not writable" in res.output and not (ro / "x.npz").exists()


def test_plain_pickles_of_every_protocol_load(tmp_path):
    for f in plain_pickles(tmp_path):
        res = runner.invoke(app, ["motion", "info", str(f)])
        assert res.exit_code == 0, f"{f.name}: {res.output}"
        assert "frames 91" in res.output


@pytest.mark.parametrize("size", [(16, 12), (12, 16), (96, 40), (62, 48)])
def test_a_video_too_small_for_the_pose_model_is_refused(tmp_path, size):
    import cv2
    import numpy as np

    path = tmp_path / "tiny.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, size)
    for i in range(6):
        w.write(np.full((size[1], size[0], 3), 30 * i, np.uint8))
    w.release()
    out = tmp_path / "v.npz"
    res = runner.invoke(app, ["video", str(path), "-o", str(out), "--landmarks", str(tmp_path / "lm.npz")])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2
    assert lines == [f"error: {path}: field 'frame size': {size[0]}x{size[1]} pixels is too small for the pose "
                     "model; rpgkit video needs at least 64x48 (or 48x64)"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.avi"]


def test_the_smallest_frame_size_reaches_the_pose_model(tmp_path):
    import cv2
    import numpy as np

    path = tmp_path / "small.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (48, 64))
    for i in range(6):
        w.write(np.full((64, 48, 3), 30 * i, np.uint8))
    w.release()
    res = runner.invoke(app, ["video", str(path), "-o", str(tmp_path / "v.npz")])
    assert res.exit_code == 2 and "no person found in any of the 6 frames" in res.output  # an empty room
