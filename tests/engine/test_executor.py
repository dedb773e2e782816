"""Streaming execution: order, windows, state, optional ports, faults, shared nodes, caching."""

from __future__ import annotations

from pathlib import Path

import pytest

from workbench.errors import NodeFailure
from workbench.executor import Executor
from workbench.pipeline import load_graph
from workbench.recording import Recording

SPEC = """\
name: numbers
nodes:
  - id: count
    plugin: example.counter
    params: {frames: FRAMES}
  - id: double
    plugin: example.scale
    in: {x: count.count}
  - id: smooth
    plugin: example.window_sum
    in: {x: double.y}
    params: {window: WINDOW, align: ALIGN}
  - id: total
    plugin: example.running_sum
    in: {x: smooth.sum}
  - id: both
    plugin: example.add
    in: {a: total.total, b: double.y}
"""


def spec_file(tmp_path: Path, frames: int = 8, window: int = 3, align: str = "centre", name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(SPEC.replace("FRAMES", str(frames)).replace("WINDOW", str(window)).replace("ALIGN", align))
    return path


def values(path: Path, topic: str) -> list[float]:
    return [m.value for t, _, m in Recording(path).messages([topic])]


def frames_of(path: Path, topic: str) -> list[int]:
    return [m.frame for _, _, m in Recording(path).messages([topic])]


pytestmark = pytest.mark.usefixtures("example_plugin")


def run(path: Path, out: Path, **options) -> list:
    graph, bound = load_graph(path)
    return Executor([graph], bound, records=[out], **options).run()


def test_centred_window_delays_but_keeps_frames_aligned(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    (result,) = run(spec_file(tmp_path), out)
    doubled = [2.0 * i for i in range(8)]
    assert values(out, "/double/y") == doubled
    centred = [sum(doubled[max(0, i - 1): i + 2]) for i in range(8)]
    assert values(out, "/smooth/sum") == centred
    running = [sum(centred[: i + 1]) for i in range(8)]
    assert values(out, "/total/total") == running
    assert values(out, "/both/sum") == [r + d for r, d in zip(running, doubled, strict=True)]
    assert frames_of(out, "/both/sum") == list(range(8))
    assert result.frames == 8
    assert result.stats["smooth"].frames == 8


def test_trailing_window(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    run(spec_file(tmp_path, window=5, align="trailing"), out)
    doubled = [2.0 * i for i in range(8)]
    assert values(out, "/smooth/sum") == [sum(doubled[max(0, i - 4): i + 1]) for i in range(8)]


def test_windows_in_series_each_see_their_own_frames(tmp_path: Path) -> None:
    # A centred window feeding another (features.motion_energy centred, then the multi-frame
    # pose): the second waits for the first's delayed outputs, and frames stay aligned.
    spec = tmp_path / "series.yaml"
    spec.write_text(
        "name: series\nnodes:\n  - id: count\n    plugin: example.counter\n    params: {frames: 9}\n"
        "  - id: first\n    plugin: example.window_sum\n    in: {x: count.count}\n"
        "    params: {window: 5, align: centre}\n"
        "  - id: second\n    plugin: example.window_sum\n    in: {x: first.sum}\n"
        "    params: {window: 3, align: centre}\n"
    )
    out = tmp_path / "run.mcap"
    run(spec, out)
    counts = values(out, "/count/count")
    first = [sum(counts[max(0, i - 2): i + 3]) for i in range(9)]
    assert values(out, "/first/sum") == first
    assert values(out, "/second/sum") == [sum(first[max(0, i - 1): i + 2]) for i in range(9)]
    assert frames_of(out, "/second/sum") == list(range(9))


def test_output_is_deterministic(tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    run(spec_file(tmp_path), a)
    run(spec_file(tmp_path), b)
    for topic in ("/both/sum", "/smooth/sum"):
        assert values(a, topic) == values(b, topic)


def test_timings_and_spec_are_recorded(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    run(spec_file(tmp_path), out)
    recording = Recording(out)
    assert recording.counts()["/smooth/_timing"] == 8
    assert b"example.window_sum" in recording.attachments["pipeline.yaml"]
    assert "identities" in recording.metadata["workbench"]


def test_failure_names_node_and_frame_and_keeps_the_recording(tmp_path: Path) -> None:
    path = tmp_path / "f.yaml"
    path.write_text(
        "nodes:\n  - id: count\n    plugin: example.counter\n    params: {frames: 50}\n"
        "  - id: boom\n    plugin: example.fail_at\n    in: {x: count.count}\n    params: {at: 37}\n"
    )
    out = tmp_path / "run.mcap"
    with pytest.raises(NodeFailure) as info:
        run(path, out)
    assert str(info.value) == (
        "node 'boom' (example.fail_at) failed at frame 37: the example node was told to fail here"
    )
    assert frames_of(out, "/boom/y") == list(range(37))


def test_wrong_message_type_is_a_named_failure(tmp_path: Path) -> None:
    path = tmp_path / "w.yaml"
    path.write_text(
        "nodes:\n  - id: count\n    plugin: example.counter\n"
        "  - id: bad\n    plugin: example.fail_at\n    in: {x: count.count}\n    params: {at: 2, wrong_type: true}\n"
    )
    with pytest.raises(NodeFailure, match=r"node 'bad' \(example.fail_at\) failed at frame 2: output port 'y' got Text, expected example.Number"):
        run(path, tmp_path / "run.mcap")


def test_two_specs_share_their_common_upstream(tmp_path: Path) -> None:
    a = spec_file(tmp_path, window=3, name="a.yaml")
    b = spec_file(tmp_path, window=5, name="b.yaml")
    (ga, bound), (gb, _) = load_graph(a), load_graph(b)
    out_a, out_b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    executor = Executor([ga, gb], bound, records=[out_a, out_b])
    result_a, result_b = executor.run()
    assert len(executor.plan.units) == 2 + 3 + 3  # count and double once; the rest per spec
    assert result_a.stats["double"] is result_b.stats["double"]
    assert result_a.stats["double"].shared_by == 2 and result_a.stats["double"].frames == 8
    solo = tmp_path / "solo.mcap"
    run(b, solo)
    assert values(out_b, "/both/sum") == values(solo, "/both/sum")


def test_cache_skips_unchanged_nodes_on_a_rerun(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    first, second = tmp_path / "1.mcap", tmp_path / "2.mcap"
    run(spec_file(tmp_path), first, cache_dir=cache)
    graph, bound = load_graph(spec_file(tmp_path, window=5))
    (result,) = Executor([graph], bound, records=[second], cache_dir=cache).run()
    served = {n: s.served_from for n, s in result.stats.items()}
    assert served["count"] == "cache" and served["double"] == "cache"
    assert served["smooth"] == "executed"
    fresh = tmp_path / "fresh.mcap"
    run(spec_file(tmp_path, window=5), fresh)
    assert values(second, "/both/sum") == values(fresh, "/both/sum")


def test_replay_takes_recorded_upstream_outputs(tmp_path: Path) -> None:
    first, second = tmp_path / "1.mcap", tmp_path / "2.mcap"
    run(spec_file(tmp_path), first)
    graph, bound = load_graph(spec_file(tmp_path, window=5))
    (result,) = Executor([graph], bound, records=[second], replay=first).run()
    assert result.stats["double"].served_from == "replay"
    assert result.stats["smooth"].served_from == "executed"
    fresh = tmp_path / "fresh.mcap"
    run(spec_file(tmp_path, window=5), fresh)
    assert values(second, "/both/sum") == values(fresh, "/both/sum")


def test_max_frames(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    (result,) = run(spec_file(tmp_path, frames=100), out, max_frames=10)
    assert result.frames == 10
    assert len(values(out, "/both/sum")) == 10


def test_a_sink_runs_even_when_only_other_channels_are_recorded(tmp_path: Path) -> None:
    sink_file = tmp_path / "sink.txt"
    path = tmp_path / "sink.yaml"
    path.write_text(
        "nodes:\n  - id: count\n    plugin: example.counter\n    params: {frames: 4}\n"
        f"  - id: keep\n    plugin: example.collect\n    in: {{x: count.count}}\n    params: {{path: '{sink_file}'}}\n"
        "record:\n  channels: ['/count/*']\n"
    )
    run(path, tmp_path / "run.mcap")
    assert sink_file.read_text().split("\n")[:4] == ["0 0", "1 1", "2 2", "3 3"]
