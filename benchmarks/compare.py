"""How long ``compare`` takes over two 1,000-frame runs against a truth; prints JSON.

Each recording holds one person's 15-joint 2D pose per frame and two nodes' timings; the runs are
the truth plus noise. Run: ``.venv/bin/python benchmarks/compare.py [--frames N] [--report]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from plugins.messages import JOINTS, Joint2D, Person2D, Pose2D
from plugins.metrics import Pose2DAccuracy, Speed
from workbench import Timing
from workbench.compare import compare
from workbench.recording import Recorder
from workbench.report import write_report

FRAME_NS = 33_333_333


def write_run(path: Path, base: np.ndarray, noise: float, seed: int, truth: bool = False) -> None:
    """``base`` (frames, joints, 2) plus Gaussian noise of ``noise`` pixels, as a recording."""
    rng = np.random.default_rng(seed)
    topic = "/truth/pose2d" if truth else "/infer/pose2d"
    with Recorder(path, metadata={"workbench": {"spec_name": path.stem}}) as recorder:
        for frame, pose in enumerate(base + rng.normal(0.0, noise, base.shape)):
            joints = {name: Joint2D(x=float(x), y=float(y)) for name, (x, y) in zip(JOINTS, pose, strict=True)}
            recorder.write(topic, Pose2D(frame=frame, people=[Person2D(joints=joints)]), frame * FRAME_NS)
            if not truth:
                for node, seconds in (("source", 0.002), ("infer", 0.02)):
                    recorder.write(f"/{node}/_timing", Timing(frame=frame, node=node, seconds=seconds), frame * FRAME_NS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--report", action="store_true", help="also time write_report")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    # A person 30 px per upper arm drifting across the frame.
    base = rng.uniform(100, 400, (len(JOINTS), 2))[None] + np.linspace(0, 200, args.frames)[:, None, None]
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        write_run(root / "truth.mcap", base, 0.0, 1, truth=True)
        runs = [root / "a.mcap", root / "b.mcap"]
        for seed, (path, noise) in enumerate(zip(runs, (5.0, 15.0), strict=True)):
            write_run(path, base, noise, seed + 2)
        metrics = [Pose2DAccuracy(), Speed()]
        compare(runs[:1], root / "truth.mcap", metrics=metrics)  # loads the registry and imports
        start = time.perf_counter()
        comparison = compare(runs, root / "truth.mcap", metrics=metrics)
        seconds = time.perf_counter() - start
        result = {
            "benchmark": "compare",
            "runs": len(runs),
            "frames_per_run": args.frames,
            "compare_seconds": round(seconds, 3),
            "frames_per_second": round(len(runs) * args.frames / seconds, 1),
            "frame_error_rate": [run.scores[0].summary["frame_error_rate"] for run in comparison.runs],
        }
        if args.report:
            start = time.perf_counter()
            write_report(comparison, root / "report")
            result["report_seconds"] = round(time.perf_counter() - start, 3)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
