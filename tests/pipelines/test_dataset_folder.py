"""A rendered dataset folder as a run's input: video and truth bound by name, truth found by compare."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ORACLE = """\
name: oracle
inputs:
  video: the rendered video
  truth: its truth
nodes:
  - id: source
    plugin: video.file
    params: {path: "${input.video}"}
  - id: oracle
    plugin: dataset.truth
    params: {path: "${input.truth}"}
record:
  channels: ["/oracle/pose2d", "/oracle/pose3d"]
"""


def workbench(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "workbench.cli", *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("clip") / "walk"
    done = workbench("dataset", "render", "--clip", "walk", "--view", "front", "--frames", "20", "--size", "160x120", "--out", str(out))
    assert done.returncode == 0, done.stderr
    return out


def test_truth_is_bound_from_the_folder_and_found_by_compare(dataset: Path, tmp_path: Path) -> None:
    spec = tmp_path / "oracle.yaml"
    spec.write_text(ORACLE)
    run = tmp_path / "oracle.mcap"
    done = workbench("run", str(spec), "--input", str(dataset), "--record", str(run))
    assert done.returncode == 0, done.stderr
    scored = workbench("compare", str(run), "--json")
    assert scored.returncode == 0, scored.stderr
    result = json.loads(scored.stdout)
    scores = {(s["metric"], s["topic"]): s for r in result["runs"] for s in r["scores"]}
    pose2d = scores[("pose2d", "/oracle/pose2d")]
    assert pose2d["summary"]["frame_error_rate"] == 0.0
    assert pose2d["summary"]["frames"] == 20
    assert scores[("pose3d", "/oracle/pose3d")]["summary"]["mpjpe"] < 1e-6


def test_a_truth_shorter_than_the_run_is_an_error(dataset: Path, tmp_path: Path) -> None:
    spec = tmp_path / "oracle.yaml"
    spec.write_text(ORACLE)
    run = tmp_path / "oracle.mcap"
    assert workbench("run", str(spec), "--input", str(dataset), "--record", str(run)).returncode == 0
    short = tmp_path / "short"
    done = workbench("dataset", "render", "--clip", "walk", "--view", "front", "--frames", "8", "--size", "160x120", "--out", str(short))
    assert done.returncode == 0, done.stderr
    scored = workbench("compare", str(run), "--truth", str(short / "truth.mcap"))
    assert scored.returncode == 2
    message = scored.stderr.strip()
    assert message.startswith("error: truth ") and "has 8 frames" in message and "20" in message
    assert "Traceback" not in message
