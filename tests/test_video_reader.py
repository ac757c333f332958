"""Video reading: metadata, frame ranges, rotation, and clear errors for bad files (tiny synthetic videos)."""

from __future__ import annotations

import subprocess

import cv2
import numpy as np
import pytest

from rpgkit.video.reader import FrameRange, VideoError, VideoReader, probe_video


def _write(path, n=30, size=(64, 48), fourcc="MJPG", fps=20.0):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, size)
    assert w.isOpened()
    for i in range(n):
        f = np.zeros((size[1], size[0], 3), np.uint8)
        f[:, : size[0] // 2] = (0, 0, 255)  # BGR red on the left half
        cv2.putText(f, str(i), (2, size[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
        w.write(f)
    w.release()
    return path


@pytest.fixture
def avi(tmp_path):
    return _write(tmp_path / "clip.avi")


def test_probe_reports_fps_count_and_size(avi):
    info = probe_video(avi)
    assert (info.fps, info.frame_count, info.width, info.height, info.rotation_deg) == (20.0, 30, 64, 48, 0)
    assert info.codec == "MJPG"
    assert info.duration_s == pytest.approx(1.5)


@pytest.mark.parametrize("fourcc,suffix", [("mp4v", ".mp4"), ("MJPG", ".mov"), ("VP80", ".webm")])
def test_other_containers(tmp_path, fourcc, suffix):
    path = _write(tmp_path / f"clip{suffix}", n=12, fourcc=fourcc)
    frames = list(VideoReader(path))
    assert len(frames) >= 11  # webm frame counts are estimates
    assert frames[0][1].shape == (48, 64, 3)


def test_frames_are_rgb_and_ranges_are_respected(avi):
    reader = VideoReader(avi, FrameRange(start=3, end=20, stride=4))
    got = list(reader)
    assert [i for i, _ in got] == [3, 7, 11, 15, 19] == list(reader.indices)
    assert reader.fps == pytest.approx(5.0)
    rgb = got[0][1]
    assert rgb[:, :10, 0].mean() > 200 and rgb[:, :10, 2].mean() < 60  # red is channel 0 in RGB


def test_rotation_metadata_turns_frames_upright(tmp_path):
    import imageio_ffmpeg

    src = _write(tmp_path / "land.mp4", n=10, fourcc="mp4v")
    dst = tmp_path / "portrait.mp4"
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-display_rotation", "90",
                    "-i", str(src), "-c", "copy", str(dst)], check=True)
    info = probe_video(dst)
    assert info.rotation_deg in (90, 270)
    assert (info.width, info.height) == (48, 64)
    _, frame = next(iter(VideoReader(dst)))
    assert frame.shape == (64, 48, 3)


def test_truncated_file_is_reported(avi, tmp_path):
    data = avi.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(VideoError, match="truncated"):
        list(VideoReader(cut))
    assert len(list(VideoReader(cut, allow_short=True))) < 30


def test_truncated_mp4_header_is_reported(tmp_path):
    src = _write(tmp_path / "a.mp4", n=10, fourcc="mp4v")
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(src.read_bytes()[:200])
    with pytest.raises(VideoError, match="cut.mp4"):
        list(VideoReader(cut))


@pytest.mark.parametrize("name,content,match", [
    ("missing.mp4", None, "no such file"),
    ("notes.txt", b"hello", "unsupported video type '.txt'"),
    ("garbage.mp4", b"\x00" * 4096, "cut|cannot open|no decodable"),
])
def test_bad_files_give_clear_errors(tmp_path, name, content, match):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(VideoError, match=match) as exc:
        probe_video(path)
    assert name in str(exc.value)


def test_bad_ranges(avi):
    with pytest.raises(VideoError, match="past the last frame"):
        VideoReader(avi, FrameRange(start=30))
    with pytest.raises(VideoError, match="bad frame range"):
        VideoReader(avi, FrameRange(start=5, end=5))
    with pytest.raises(VideoError, match="stride"):
        VideoReader(avi, FrameRange(stride=0))
