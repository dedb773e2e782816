"""Runtime faults: a node that raises, or returns the wrong type, costs the run but not the recording."""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from workbench.recording import Recording

SPEC = """\
name: faults
nodes:
  - id: count
    plugin: example.counter
    params: {frames: FRAMES, fps: FPS}
  - id: step
    plugin: example.fail_at
    in: {x: count.count}
    params: {at: AT, wrong_type: WRONG}
"""


def spec(tmp_path: Path, frames: int = 60, at: int = 37, wrong: bool = False, fps: float = 25.0) -> Path:
    path = tmp_path / "faults.yaml"
    path.write_text(
        SPEC.replace("FRAMES", str(frames)).replace("AT", str(at)).replace("WRONG", str(wrong).lower())
        .replace("FPS", str(fps))
    )
    return path


def test_a_plugin_that_raises_at_frame_n(cli, tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    outcome = cli("run", spec(tmp_path), "--record", out)
    assert outcome.code == 1
    assert outcome.err.strip() == (
        "error: node 'step' (example.fail_at) failed at frame 37: the example node was told to fail here"
    )
    recording = Recording(out)
    assert recording.complete
    assert [m.frame for _, _, m in recording.messages(["/step/y"])] == list(range(37))


def test_a_plugin_that_returns_the_wrong_message_type(cli, tmp_path: Path) -> None:
    outcome = cli("run", spec(tmp_path, at=5, wrong=True), "--record", tmp_path / "run.mcap")
    assert outcome.code == 1
    assert outcome.err.strip() == (
        "error: node 'step' (example.fail_at) failed at frame 5: "
        "output port 'step' got Text, expected example.Number".replace("port 'step'", "port 'y'")
    )


def test_sigkill_leaves_a_readable_recording_up_to_the_last_flush(workbench_cli, example_plugin, tmp_path: Path) -> None:
    frames = 160
    path = tmp_path / "long.yaml"
    path.write_text(
        "name: long\nnodes:\n  - id: count\n    plugin: example.counter\n    params: {frames: 1000000}\n"
        "  - id: slow\n    plugin: example.sleep\n    in: {x: count.count}\n    params: {seconds: 0.02}\n"
    )
    out = tmp_path / "killed.mcap"
    process = subprocess.Popen(
        [sys.executable, "-m", "workbench.cli", "run", str(path), "--record", str(out),
         "--frames", str(frames), "--progress-every", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=example_plugin,
    )
    assert process.stderr is not None
    reached = 0
    while not reached:  # the clock starts at the run's first frame, not at the interpreter's start
        match = re.match(r"frame (\d+)", process.stderr.readline())
        reached = int(match.group(1)) if match else 0
    deadline = time.monotonic() + 1.0 + random.uniform(0.1, 1.0)
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        match = re.match(r"frame (\d+)", line)
        if match:
            reached = int(match.group(1))
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    assert reached > 0
    recording = Recording(out)
    assert not recording.complete
    frames_recovered = sorted({m.frame for _, _, m in recording.messages(["/slow/y"])})
    assert frames_recovered == list(range(len(frames_recovered)))
    # One flush interval (1 s by default) at 0.02 s a frame is at most 50 frames, plus the frame in flight.
    assert reached - len(frames_recovered) <= 51
    assert recording.recovered_messages >= len(frames_recovered)


def test_ctrl_c_finishes_the_recording_cleanly(example_plugin, tmp_path: Path) -> None:
    path = tmp_path / "long.yaml"
    path.write_text(
        "name: long\nnodes:\n  - id: count\n    plugin: example.counter\n    params: {frames: 100000}\n"
        "  - id: slow\n    plugin: example.sleep\n    in: {x: count.count}\n    params: {seconds: 0.01}\n"
    )
    out = tmp_path / "interrupted.mcap"
    process = subprocess.Popen(
        [sys.executable, "-m", "workbench.cli", "run", str(path), "--record", str(out), "--progress-every", "10"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=example_plugin,
        # A shell's background job (`make test &`) ignores SIGINT, and Python keeps an inherited
        # "ignore" instead of turning SIGINT into KeyboardInterrupt: give the run a terminal's default.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert process.stderr is not None
    while not re.match(r"frame (\d+)", process.stderr.readline()):
        pass
    process.send_signal(signal.SIGINT)
    stdout, _ = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "long: interrupted" in stdout
    recording = Recording(out)
    assert recording.complete
    frames = [m.frame for _, _, m in recording.messages(["/slow/y"])]
    assert frames == list(range(len(frames))) and len(frames) >= 10
