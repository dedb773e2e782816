"""Helpers for the fault suite: run the CLI in-process and capture what a user sees."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from workbench.cli import main


@dataclass
class Outcome:
    code: int
    out: str
    err: str


@pytest.fixture
def cli(example_plugin: dict[str, str], capsys: pytest.CaptureFixture[str]):
    """``cli(*args)`` runs ``workbench ARGS`` in-process and returns its exit code and output."""

    def run(*args: str) -> Outcome:
        capsys.readouterr()
        code = main([str(a) for a in args])
        captured = capsys.readouterr()
        return Outcome(code, captured.out, captured.err)

    return run


def write_video(path: Path, frames: int = 40, size: tuple[int, int] = (64, 48), fourcc: str = "MJPG") -> Path:
    """A small synthetic video: a bright square moving across a dark background."""
    width, height = size
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25, (width, height))
    for i in range(frames):
        image = np.full((height, width, 3), 30, np.uint8)
        x = (i * 3) % max(1, width - 10)
        image[10:20, x: x + 10] = 220
        writer.write(image)
    writer.release()
    return path


VIDEO_SPEC = """\
name: video
inputs:
  video: a video file
nodes:
  - id: source
    plugin: video.file
    params: {path: "${input.video}"}
"""
