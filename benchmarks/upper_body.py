"""End-to-end frames/s of paper 000's multi-frame pipelines at 320×240, per node (JSON).

Renders a clip (``workbench dataset render``, a subprocess, into a temporary folder), then runs
``pipelines/upper_body_multiframe.yaml`` (detected candidates) and
``pipelines/upper_body_multiframe_uniform.yaml`` (an 8-px grid) in this process, pinned to one
core (``os.sched_setaffinity``, ``cv2.setNumThreads(1)``). Reports each run's frames/s (wall
time of the executor's run, decoding included) and its CPU-time frames/s (the run's process time,
set-up included) against the targets, each node's milliseconds per frame from the run's own
(wall-clock) stats, and which node costs most. The machine's load average is printed alongside:
on a shared machine the numbers are indicative.

With ``--repeats N`` each pipeline runs N times and the fastest run is reported, with every run's
frames/s beside it.

Run: ``.venv/bin/python benchmarks/upper_body.py [--clip punch] [--frames 60] [--uniform-frames 20]
[--repeats 1]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2

from workbench.pipeline import run_pipeline
from workbench.plugins import default_registry

ROOT = Path(__file__).resolve().parent.parent
PIPELINES = {
    "detected": (ROOT / "pipelines/upper_body_multiframe.yaml", 60.0),
    "uniform": (ROOT / "pipelines/upper_body_multiframe_uniform.yaml", 10.0),
}
"""Strategy → (pipeline, target frames/s)."""


def render(clip: str, frames: int, folder: Path) -> Path:
    """A rendered front-view, upper-body-framed clip at 320×240, by the CLI as a user would."""
    out = folder / clip
    workbench = Path(sys.executable).with_name("workbench")
    subprocess.run(
        [str(workbench), "dataset", "render", "--clip", clip, "--view", "front",
         "--frames", str(frames), "--size", "320x240", "--framing", "upper", "--out", str(out)],
        check=True, capture_output=True,
    )
    return out


def pin_to_one_core() -> str:
    """Run on one core (the target's premise); returns which, or why not."""
    cv2.setNumThreads(1)
    if not hasattr(os, "sched_setaffinity"):
        return "not pinned (no sched_setaffinity)"
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    return f"core {core}"


def measure(pipeline: Path, clip: Path, frames: int, target: float, registry) -> dict:
    cpu = time.process_time()
    result = run_pipeline(pipeline, inputs=[str(clip)], max_frames=frames, registry=registry)
    cpu = time.process_time() - cpu
    per_node = {
        node: round(stats.seconds / stats.frames * 1e3, 2) if stats.frames else None
        for node, stats in result.stats.items()
    }
    timed = {node: ms for node, ms in per_node.items() if ms is not None}
    fps = result.frames / result.seconds if result.seconds > 0 else float("inf")
    return {
        "pipeline": pipeline.name,
        "frames": result.frames,
        "fps": round(fps, 2),
        "target_fps": target,
        "meets_target": fps >= target,
        "ms_per_frame": round(1e3 / fps, 2),
        # CPU time is what the core would give with no other load; wall time over it shows how
        # much the machine's load stretched the per-node (wall-clock) numbers.
        "cpu_fps": round(result.frames / cpu, 2) if cpu > 0 else None,
        "wall_over_cpu": round(result.seconds / cpu, 2) if cpu > 0 else None,
        "node_ms_per_frame": per_node,
        "slowest_node": max(timed, key=timed.get) if timed else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clip", default="punch")
    parser.add_argument("--frames", type=int, default=60, help="frames of the detected run")
    parser.add_argument("--uniform-frames", type=int, default=20,
                        help="frames of the uniform run (it is the slow one)")
    parser.add_argument("--repeats", type=int, default=1, help="runs per pipeline; the fastest counts")
    args = parser.parse_args()
    report: dict[str, object] = {"load_average": [round(x, 2) for x in os.getloadavg()]}
    with tempfile.TemporaryDirectory() as tmp:
        clip = render(args.clip, max(args.frames, args.uniform_frames), Path(tmp))
        report["pinned"] = pin_to_one_core()
        report["clip"] = f"{args.clip}, front, 320x240, upper framing"
        registry = default_registry()
        for strategy, (pipeline, target) in PIPELINES.items():
            frames = args.frames if strategy == "detected" else args.uniform_frames
            # Other jobs' load only ever adds time: the fastest run is the machine's own figure.
            runs = [measure(pipeline, clip, frames, target, registry) for _ in range(args.repeats)]
            report[strategy] = {**max(runs, key=lambda run: run["fps"]), "fps_of_runs": [run["fps"] for run in runs]}
    report["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
