"""The command line as a user meets it: exit codes, one-sentence errors, summaries, inspect."""

from __future__ import annotations

import json
from pathlib import Path

SPEC = """\
name: numbers
nodes:
  - id: count
    plugin: example.counter
    params: {frames: 12}
  - id: smooth
    plugin: example.window_sum
    in: {x: count.count}
    params: {window: 3}
"""


def test_run_records_and_prints_a_summary(workbench_cli, tmp_path: Path) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "run.mcap"
    done = workbench_cli("run", str(spec), "--record", str(out), "--set", "smooth.window=5")
    assert done.returncode == 0, done.stderr
    assert "numbers: done, 12 frames" in done.stdout
    assert "example.window_sum" in done.stdout
    inspected = workbench_cli("inspect", str(out), "--json")
    assert inspected.returncode == 0, inspected.stderr
    info = json.loads(inspected.stdout)
    counts = {c["topic"]: c["message_count"] for c in info["channels"]}
    assert counts["/smooth/sum"] == 12 and counts["/count/count"] == 12
    text = workbench_cli("inspect", str(out))
    assert "/smooth/sum" in text.stdout and "example.Number" in text.stdout


def test_validate_exits_2_with_one_sentence(workbench_cli, tmp_path: Path) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC.replace("window: 3", "window: 4"))
    done = workbench_cli("validate", str(spec))
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"error: {spec}:9: node 'smooth': param 'window' must be an odd integer >= 1 (got 4)"
    )
    assert "Traceback" not in done.stderr


def test_runtime_failure_exits_1_and_keeps_the_recording(workbench_cli, tmp_path: Path) -> None:
    spec = tmp_path / "f.yaml"
    spec.write_text(SPEC + "  - id: boom\n    plugin: example.fail_at\n    in: {x: count.count}\n    params: {at: 7}\n")
    out = tmp_path / "run.mcap"
    done = workbench_cli("run", str(spec), "--record", str(out))
    assert done.returncode == 1
    assert done.stderr.strip().endswith("node 'boom' (example.fail_at) failed at frame 7: the example node was told to fail here")
    assert "Traceback" not in done.stderr
    info = json.loads(workbench_cli("inspect", str(out), "--json").stdout)
    assert {c["topic"]: c["message_count"] for c in info["channels"]}["/boom/y"] == 7


def test_missing_input_exits_2(workbench_cli, tmp_path: Path) -> None:
    spec = tmp_path / "v.yaml"
    spec.write_text("inputs: {video: a video}\nnodes:\n  - id: source\n    plugin: video.file\n    params: {path: '${input.video}'}\n")
    done = workbench_cli("run", str(spec), "--input", str(tmp_path / "nope.mp4"))
    assert done.returncode == 2
    assert done.stderr.strip() == f"error: input 'video': no such file '{tmp_path / 'nope.mp4'}'"
