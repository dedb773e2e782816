"""Soak: a long rendered stream through the multi-frame upper-body pipeline, recorded.

Reports memory growth (target < 50 MB) and the frames/s drift between the first and the last
thousand frames. The clip is a walk (it loops) seen by a following camera, so the person keeps
moving in frame for the whole stream: a clip that ends holds its last pose, and a still person
makes the later frames cheaper, which would hide a real drift. Run: ``.venv/bin/python benchmarks/soak.py [--frames 10000]`` (long: the renderer
and the pipeline both run for every frame).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
import tracemalloc
from pathlib import Path

from workbench.executor import Executor
from workbench.pipeline import load_graph, package_versions
from workbench.plugins import default_registry
from workbench.recording import Recording

ROOT = Path(__file__).resolve().parents[1]

SOAK = """\
name: soak
extends: {base}
nodes:
  - id: source
    plugin: source.rendered
    params: {{clip: walk, view: front, camera: follow, frames: {frames}, size: [320, 240]}}
"""


def node_ms_by_window(recording: Path, window: int) -> dict[str, tuple[float, float]]:
    """Per node, its mean ms per frame over the first and the last ``window`` frames."""
    timings: dict[str, list[float]] = {}
    reader = Recording(recording)
    for topic in reader.topics():
        if topic.endswith("/_timing"):
            timings[topic.split("/")[1]] = [m.seconds for _, _, m in reader.messages([topic])]
    return {
        node: (1000 * sum(s[:window]) / len(s[:window]), 1000 * sum(s[-window:]) / len(s[-window:]))
        for node, s in timings.items() if s
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--window", type=int, default=1000, help="frames per fps sample")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "soak.yaml"
        spec.write_text(SOAK.format(base=ROOT / "pipelines" / "upper_body_multiframe.yaml", frames=args.frames))
        registry = default_registry()
        graph, bound = load_graph(spec, registry=registry)
        marks: list[tuple[int, float, int]] = []
        tracemalloc.start()

        def sample(count: int) -> None:
            if count == 1 or count % args.window == 0:
                marks.append((count, time.perf_counter(), tracemalloc.get_traced_memory()[0]))

        rss_start = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        executor = Executor([graph], bound, records=[Path(tmp) / "soak.mcap"],
                            versions=package_versions(registry), on_frame=sample)
        (result,) = executor.run()
        rss_end = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        size = (Path(tmp) / "soak.mcap").stat().st_size
        window_ms = node_ms_by_window(Path(tmp) / "soak.mcap", args.window)
    first = (marks[1][0] - marks[0][0]) / (marks[1][1] - marks[0][1])
    last = (marks[-1][0] - marks[-2][0]) / (marks[-1][1] - marks[-2][1])
    print(json.dumps({
        "benchmark": "soak",
        "frames": result.frames,
        "fps_first_window": first,
        "fps_last_window": last,
        "fps_drift_percent": 100 * (last - first) / first,
        "traced_mb_after_first_window": marks[1][2] / 1e6,
        "traced_mb_at_end": marks[-1][2] / 1e6,
        "memory_growth_mb": (marks[-1][2] - marks[1][2]) / 1e6,
        "max_rss_growth_mb": (rss_end - rss_start) / 1024,
        "recording_mb": size / 1e6,
        "target_growth_mb": 50.0,
        "ms_per_frame": {n: 1000 * st.seconds / max(st.frames, 1) for n, st in result.stats.items()},
        "ms_per_frame_first_and_last_window": window_ms,
        "load_average": os.getloadavg()[0],
    }, indent=2))


if __name__ == "__main__":
    main()
