"""``rpgkit video`` on short segments of the real taiji.mp4, the pose backends, and error paths."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.errors import UnknownNameError
from rpgkit.human import load_human_clip
from rpgkit.video import FrameRange, VideoReader, backend_names, make_backend

runner = CliRunner()


@pytest.fixture(scope="module")
def taiji(rpgkit_data):
    return rpgkit_data / "video" / "taiji.mp4"


def test_mediapipe_backend_finds_the_person(taiji):
    est = make_backend("mediapipe")
    try:
        frames = list(VideoReader(taiji, FrameRange(0, 6)))
        out = [est(rgb) for _, rgb in frames]
    finally:
        est.close()
    assert all(o is not None for o in out)
    lm = out[-1]
    assert lm.image_xy.shape == (33, 2) and lm.world_xyz.shape == (33, 3) and lm.visibility.shape == (33,)
    assert 0 < lm.image_xy[:, 0].min() and lm.image_xy[:, 0].max() < 1280
    assert lm.visibility[[11, 12, 23, 24]].min() > 0.9
    # world landmarks are metric: shoulder width of an adult, hips at the origin
    assert 0.25 < np.linalg.norm(lm.world_xyz[11] - lm.world_xyz[12]) < 0.5
    assert np.linalg.norm(0.5 * (lm.world_xyz[23] + lm.world_xyz[24])) < 0.02


def test_unknown_backend_lists_the_valid_ones():
    with pytest.raises(UnknownNameError, match="valid pose backends"):
        make_backend("openpose")
    assert {"mediapipe", "npz"} <= set(backend_names())


def test_cli_writes_clip_report_and_preview(taiji, tmp_path):
    out, rep, prev, lm, png = (tmp_path / n for n in ("clip.npz", "report.json", "prev.mp4", "lm.npz", "p.png"))
    res = runner.invoke(app, ["video", str(taiji), "--end", "30", "-o", str(out), "--report", str(rep),
                              "--preview", str(prev), "--landmarks", str(lm), "--plot", str(png)])
    assert res.exit_code == 0, res.output
    assert png.stat().st_size > 20_000
    clip = load_human_clip(out)
    assert clip.num_frames == 30 and clip.poses.shape == (30, 72)
    assert abs(clip.fps - 23.976) < 0.01
    r = json.loads(rep.read_text())
    for key in ("frames", "detected_frac", "bone_length_cv", "jitter", "foot_ground_err_mm", "fps_processed",
                "reprojection_px_mean"):
        assert key in r
    assert r["frames"] == 30 and r["detected_frac"] == 1.0
    assert r["reprojection_px_mean"] < 20.0 and r["foot_ground_err_mm"] < 30.0
    assert 1.4 < r["stature_m"] < 1.9
    z = clip.joints[..., 2]
    assert abs(np.percentile(z.min(axis=1), 50)) < 0.1  # the feet are at floor height, head above 1.4 m
    assert clip.joint("head")[:, 2].mean() > 1.3
    cap = cv2.VideoCapture(str(prev))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 30 and int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) > 900
    cap.release()
    # the landmark cache makes a second run skip the pose model, and the npz backend replays it
    res2 = runner.invoke(app, ["video", str(taiji), "--end", "30", "-o", str(out), "--landmarks", str(lm)])
    assert res2.exit_code == 0 and "landmarks reused" in res2.output
    res3 = runner.invoke(app, ["video", str(taiji), "--end", "30", "-o", str(tmp_path / "c3.npz"),
                               "--backend", "npz", "--landmarks", str(lm)])
    assert res3.exit_code == 0, res3.output
    np.testing.assert_allclose(load_human_clip(tmp_path / "c3.npz").joints, clip.joints, atol=1e-9)


def test_cli_stride_halves_the_frame_rate(taiji, tmp_path):
    out = tmp_path / "s.npz"
    res = runner.invoke(app, ["video", str(taiji), "--start", "100", "--end", "140", "--stride", "2", "-o", str(out)])
    assert res.exit_code == 0, res.output
    clip = load_human_clip(out)
    assert clip.num_frames == 20 and abs(clip.fps - 23.976 / 2) < 0.01


def test_cli_no_person_is_a_clear_error(tmp_path):
    path = tmp_path / "empty_room.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (160, 120))
    rng = np.random.default_rng(0)
    for _ in range(8):
        w.write(cv2.GaussianBlur(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8), (9, 9), 3))
    w.release()
    res = runner.invoke(app, ["video", str(path), "-o", str(tmp_path / "x.npz")])
    assert res.exit_code == 2
    text = " ".join(res.output.split())
    assert "no person found in any of the 8 frames" in text and "empty_room.avi" in text
    assert not (tmp_path / "x.npz").exists()


def test_cli_truncated_video_is_a_clear_error(taiji, tmp_path):
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(taiji.read_bytes()[:100_000])
    res = runner.invoke(app, ["video", str(cut), "-o", str(tmp_path / "x.npz")])
    text = " ".join(res.output.split())
    assert res.exit_code == 2 and "cut.mp4" in text and "Traceback" not in text


def test_seeking_to_start_gives_the_same_frames_as_reading_through(taiji):
    through = {i: f for i, f in VideoReader(taiji, FrameRange(0, 45)) if i in (40, 44)}
    seeked = dict(VideoReader(taiji, FrameRange(40, 45, 4)))
    assert sorted(seeked) == [40, 44]
    for i in (40, 44):
        np.testing.assert_array_equal(seeked[i], through[i])
