"""Paper 001's pipelines end to end: rendered clips through the simulated detector and a ragdoll,
and the real pedestrian clip through silhouettes and tracking."""

from __future__ import annotations

import collections
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from plugins.messages import Action
from tests.conftest import ROOT, SHARED_DATA
from workbench.foxglove import SceneUpdate
from workbench.recording import Recording, default_types

PIPELINES = ROOT / "pipelines"
SPECS = ["ragdoll_action.yaml", "ragdoll_action_pymunk.yaml", "ragdoll_action_video.yaml"]
REAL_VIDEO = SHARED_DATA / "real" / "openpose" / "video.avi"


def _workbench(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "workbench.cli", *args], capture_output=True, text=True, timeout=300,
        cwd=ROOT,
    )


def _labels(path: Path, topic: str) -> dict[int, list[str]]:
    types = {**default_types(), Action.type_name: Action}
    out: dict[int, list[str]] = collections.defaultdict(list)
    with Recording(path, types) as recording:
        for _, _, message in recording.messages([topic]):
            for person in message.people:
                out[person.id].append(person.label)
    return dict(out)


@pytest.mark.parametrize("spec", SPECS)
def test_ragdoll_pipelines_validate(spec):
    result = _workbench("validate", str(PIPELINES / spec))
    assert result.returncode == 0, result.stderr


@pytest.fixture(scope="module")
def walk_right(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("walk-right")
    result = _workbench(
        "dataset", "render", "--clip", "walk", "--view", "right", "--frames", "40", "--size", "320x240",
        "--out", str(out),
    )
    assert result.returncode == 0, result.stderr
    return out


def test_pybullet_pipeline_labels_a_rendered_walk_and_records_a_3d_scene(walk_right, tmp_path):
    record = tmp_path / "run.mcap"
    result = _workbench(
        "run", str(PIPELINES / "ragdoll_action.yaml"), "--input", str(walk_right), "--record", str(record),
    )
    assert result.returncode == 0, result.stderr
    labels = _labels(record, "/labels/action")[0]
    # Measured 0.95 of 60 frames on this view (notes/paper001.md); the first frames start from the
    # standing rest pose, so a majority is what 40 frames can promise.
    assert labels.count("walk") > len(labels) / 2
    with Recording(record, default_types()) as recording:
        scenes = [m for t, _, m in recording.messages(["/ragdoll/scene"])]
    assert scenes and isinstance(scenes[-1], SceneUpdate) and scenes[-1].entities
    compare = _workbench("compare", str(record), "--json")
    assert compare.returncode == 0, compare.stderr
    scores = {s["metric"]: s["summary"] for s in json.loads(compare.stdout)["runs"][0]["scores"]}
    assert scores["pose3d"]["mpjpe"] < 0.15  # body heights, after similarity alignment


def test_pymunk_pipeline_runs_on_a_rendered_walk(walk_right, tmp_path):
    record = tmp_path / "run.mcap"
    result = _workbench(
        "run", str(PIPELINES / "ragdoll_action_pymunk.yaml"), "--input", str(walk_right),
        "--record", str(record), "--frames", "20",
    )
    assert result.returncode == 0, result.stderr
    labels = _labels(record, "/ragdoll/action")
    # Every frame but the first, whose rest-pose ragdoll has no travel yet and claims no label.
    assert list(labels) == [0] and len(labels[0]) == 19
    assert set(labels[0]) <= {"stand", "walk", "run"}


def test_two_rendered_people_get_two_tracks_and_their_own_actions(tmp_path):
    data = tmp_path / "two"
    result = _workbench(
        "dataset", "render", "--clip", "walk", "--second-person", "run", "--view", "left", "--frames", "40",
        "--size", "320x240", "--out", str(data),
    )
    assert result.returncode == 0, result.stderr
    # The rendered pipeline with tracking by detection between the detector and the ragdolls, so
    # the ids the ragdolls see are the tracker's, not the truth's.
    spec = yaml.safe_load((PIPELINES / "ragdoll_action.yaml").read_text())
    nodes = spec["nodes"]
    at = next(i for i, node in enumerate(nodes) if node["id"] == "ragdoll")
    nodes.insert(at, {"id": "tracks", "plugin": "hints.track", "in": {"hints": "hints.hints"}})
    nodes[at + 1]["in"]["hints"] = "tracks.hints"
    spec_path = tmp_path / "two_people.yaml"
    spec_path.write_text(yaml.safe_dump(spec))
    record = tmp_path / "two.mcap"
    result = _workbench("run", str(spec_path), "--input", str(data), "--record", str(record))
    assert result.returncode == 0, result.stderr
    labels = _labels(record, "/ragdoll/action")
    assert len(labels) == 2, f"track ids {sorted(labels)}"
    majority = sorted(collections.Counter(track).most_common(1)[0][0] for track in labels.values())
    # Measured: the walker 35/40 walk, the runner 22/40 run (11 walk) without the tracker.
    assert majority == ["run", "walk"]
    assert all(len(track) >= 30 for track in labels.values())


@pytest.mark.skipif(not REAL_VIDEO.is_file(), reason=f"needs the shared pedestrian clip {REAL_VIDEO}")
def test_video_pipeline_tracks_and_labels_real_pedestrians(tmp_path):
    record = tmp_path / "video.mcap"
    result = _workbench(
        "run", str(PIPELINES / "ragdoll_action_video.yaml"), "--input", str(REAL_VIDEO),
        "--record", str(record), "--frames", "60",
    )
    assert result.returncode == 0, result.stderr
    labels = _labels(record, "/labels/action")
    assert labels, "no person was tracked"
    frames = [label for track in labels.values() for label in track]
    share = frames.count("walk") / len(frames)
    print(f"walk share of tracked frames: {share:.2f} over {len(labels)} tracks, {len(frames)} frames")
    assert set(frames) <= {"stand", "walk", "run"}
    # Pedestrians walk. Measured: 0.57 of 255 labelled frames (2026-12-14; a track's first frame,
    # and frames whose hints all have reliability 0, get no label). The share moves with the
    # hints (hints.silhouette, hints.track): 0.45–0.57 over the day's versions.
    assert share > 0.5
