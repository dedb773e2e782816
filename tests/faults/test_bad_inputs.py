"""Bad inputs: a missing, empty, random or truncated video; bad frames. Exit 2, or a warning."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from tests.faults.conftest import VIDEO_SPEC, write_video
from workbench.recording import Recording


def run_video(cli, tmp_path: Path, video: Path):
    spec = tmp_path / "video.yaml"
    spec.write_text(VIDEO_SPEC)
    return cli("run", spec, "--input", video, "--record", tmp_path / "run.mcap")


def test_missing_video(cli, tmp_path: Path) -> None:
    outcome = run_video(cli, tmp_path, tmp_path / "missing.mp4")
    assert (outcome.code, outcome.err.strip()) == (2, f"error: input 'video': no such file '{tmp_path / 'missing.mp4'}'")


def test_empty_file(cli, tmp_path: Path) -> None:
    empty = tmp_path / "empty.mp4"
    empty.touch()
    outcome = run_video(cli, tmp_path, empty)
    assert (outcome.code, outcome.err.strip()) == (2, f"error: cannot open video '{empty}': the file is empty")


def test_random_bytes_named_mp4(cli, tmp_path: Path) -> None:
    noise = tmp_path / "noise.mp4"
    noise.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    outcome = run_video(cli, tmp_path, noise)
    assert outcome.code == 2
    assert outcome.err.strip() == f"error: cannot open video '{noise}': not a video OpenCV can decode"


def test_video_truncated_half_way_keeps_the_frames_before(cli, tmp_path: Path) -> None:
    whole = write_video(tmp_path / "whole.avi", frames=40)
    cut = tmp_path / "cut.avi"
    data = whole.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    outcome = run_video(cli, tmp_path, cut)
    assert outcome.code == 0, outcome.err
    kept = Recording(tmp_path / "run.mcap").counts()["/source/image"]
    assert 10 <= kept < 40
    assert f"warning: node 'source': video '{cut}' ended at frame {kept} of 40; keeping the frames read" in outcome.err


def test_zero_size_image_ends_the_stream_with_a_warning(cli, tmp_path: Path) -> None:
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(3):
        cv2.imwrite(str(folder / f"{i:03d}.png"), np.full((17, 33, 3), 40 * i, np.uint8))
    (folder / "003.png").touch()
    spec = tmp_path / "images.yaml"
    spec.write_text(VIDEO_SPEC.replace("video.file", "video.images"))
    outcome = cli("run", spec, "--input", folder, "--record", tmp_path / "run.mcap")
    assert outcome.code == 0, outcome.err
    assert f"image '{folder / '003.png'}' cannot be decoded; the stream ends before it" in outcome.err
    recording = Recording(tmp_path / "run.mcap")
    assert recording.counts()["/source/image"] == 3
    first = next(recording.messages(["/source/image"]))[2]
    decoded = cv2.imdecode(np.frombuffer(first.data, np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (17, 33, 3)  # odd sizes pass through untouched


def test_unreadable_recording(cli, tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.mcap"
    bogus.write_bytes(os.urandom(100))
    outcome = cli("inspect", bogus)
    assert outcome.code == 2
    assert str(bogus) in outcome.err and "Traceback" not in outcome.err
