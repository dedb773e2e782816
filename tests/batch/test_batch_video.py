"""A batch over rendered clips (dataset folders: video.mp4 + truth.mcap) and one corrupt video."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from workbench.batch import run_batch

pytestmark = pytest.mark.slow

SPEC = """\
name: frames-only
inputs:
  video: the clip's video
nodes:
  - id: frames
    plugin: video.file
    params: {path: "${input.video}"}
"""


def data_messages(path: Path) -> list[tuple[str, int, bytes]]:
    with path.open("rb") as stream:
        return [
            (channel.topic, message.log_time, bytes(message.data))
            for _, channel, message in make_reader(stream).iter_messages(log_time_order=True)
            if not channel.topic.endswith("/_timing")
        ]


@pytest.fixture(scope="module")
def clips(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    root = tmp_path_factory.mktemp("rendered")
    folders = []
    for clip in ("walk", "punch"):
        out = root / clip
        subprocess.run(
            [sys.executable, "-m", "workbench.cli", "dataset", "render", "--clip", clip,
             "--view", "front", "--frames", "8", "--size", "160x120", "--out", str(out)],
            check=True, capture_output=True, timeout=120,
        )
        folders.append(str(out))
    broken = root / "broken"
    broken.mkdir()
    (broken / "video.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42 not really a video")
    return [*folders, str(broken)]


def test_rendered_clips_on_dask_match_local_and_a_corrupt_video_is_reported(
    clips: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from workbench.plugins import default_registry

    monkeypatch.setenv("WORKBENCH_PLUGINS", "messages,video")
    default_registry.cache_clear()
    spec = tmp_path / "frames.yaml"
    spec.write_text(SPEC)
    try:
        local = run_batch(spec, clips, tmp_path / "local", progress=False)
        on_dask = run_batch(spec, clips, tmp_path / "dask", executor="dask", workers=2, progress=False)
    finally:
        default_registry.cache_clear()
    for summary in (local, on_dask):
        assert [(j.name, j.status) for j in summary.jobs] == [
            ("walk", "ok"), ("punch", "ok"), ("broken", "failed"),
        ]
        broken = summary.job("broken")
        assert broken.error_type == "InputError" and "video.mp4" in (broken.error or "")
        assert summary.exit_code == 2
    for name in ("walk", "punch"):
        frames = data_messages(tmp_path / "local" / f"{name}.mcap")
        assert len(frames) == 8
        assert frames == data_messages(tmp_path / "dask" / f"{name}.mcap")
