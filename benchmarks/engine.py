"""Engine benchmark: executor overhead per node per frame, recording throughput, memory over 10k frames.

Prints one JSON object. Run: ``.venv/bin/python benchmarks/engine.py``.
"""

from __future__ import annotations

import gc
import json
import resource
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

from pydantic import BaseModel, ConfigDict

from workbench import Input, Kind, Message, Node, Output, Window
from workbench.executor import Executor
from workbench.graph import build_graph
from workbench.plugins import Registry
from workbench.spec import load_spec


class Tick(Message):
    type_name: ClassVar[str] = "bench.Tick"
    value: int


class SourceParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    frames: int = 1000


class TickSource(Node):
    name: ClassVar[str] = "bench.source"
    kind: ClassVar[Kind] = Kind.SOURCE
    outputs = {"tick": Output(Tick)}
    Params = SourceParams

    def frames(self) -> Iterator[tuple[int, dict[str, Message]]]:
        for i in range(self.params.frames):
            yield i * 40_000_000, {"tick": Tick(value=i)}


class PassThrough(Node):
    name: ClassVar[str] = "bench.pass"
    inputs = {"tick": Input(Tick)}
    outputs = {"tick": Output(Tick)}

    def process(self, frame: int, tick: Tick) -> dict[str, Message]:
        return {"tick": tick}


class Windowed(Node):
    name: ClassVar[str] = "bench.window"
    kind: ClassVar[Kind] = Kind.WINDOWED
    inputs = {"tick": Input(Tick)}
    outputs = {"tick": Output(Tick)}

    def window(self) -> Window:
        return Window(7)

    def process(self, frame: int, tick: list[Tick]) -> dict[str, Message]:
        return {"tick": tick[len(tick) // 2]}


def registry() -> Registry:
    reg = Registry()
    for node_type in (TickSource, PassThrough, Windowed):
        reg.node_types[node_type.name] = node_type
    return reg


def chain_spec(folder: Path, frames: int, depth: int, windowed: bool = False, record: bool = False) -> Path:
    lines = ["name: bench", "nodes:", "  - id: n0", "    plugin: bench.source", f"    params: {{frames: {frames}}}"]
    for i in range(1, depth + 1):
        plugin = "bench.window" if windowed and i == depth // 2 else "bench.pass"
        lines += [f"  - id: n{i}", f"    plugin: {plugin}", f"    in: {{tick: n{i - 1}.tick}}"]
    path = folder / f"chain-{frames}-{depth}-{windowed}-{record}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def run(path: Path, record: Path | None) -> float:
    graph = build_graph(load_spec(path), registry())
    start = time.perf_counter()
    Executor([graph], {}, records=[record]).run()
    return time.perf_counter() - start


def overhead_per_node_frame(folder: Path, frames: int = 4000) -> dict[str, float]:
    shallow = run(chain_spec(folder, frames, 1), None)
    deep = run(chain_spec(folder, frames, 21), None)
    per = (deep - shallow) / (20 * frames)
    deep_w = run(chain_spec(folder, frames, 21, windowed=True), None)
    per_w = (deep_w - shallow) / (20 * frames)
    return {"executor_us_per_node_frame": per * 1e6, "executor_us_per_node_frame_with_window": per_w * 1e6,
            "target_us": 20.0}


def recording_throughput(folder: Path, frames: int = 3000, depth: int = 10) -> dict[str, float]:
    path = chain_spec(folder, frames, depth)
    bare = run(path, None)
    out = folder / "rec.mcap"
    recorded = run(path, out)
    messages = frames * (depth + 1) * 2 - frames  # outputs + timings (the source has timings too)
    recording_seconds = max(recorded - bare, 1e-9)
    size = out.stat().st_size
    return {"recorded_messages": messages, "recording_messages_per_s": messages / recording_seconds,
            "recording_mb_per_s": size / 1e6 / recording_seconds, "recording_bytes": size}


def memory_over_stream(folder: Path, frames: int = 10_000) -> dict[str, float]:
    path = chain_spec(folder, frames, 6, windowed=True)
    out = folder / "long.mcap"
    gc.collect()
    tracemalloc.start()
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    graph = build_graph(load_spec(path), registry())
    peaks = []

    def sample(count: int) -> None:
        if count % 1000 == 0:
            peaks.append(tracemalloc.get_traced_memory()[0])

    Executor([graph], {}, records=[out], on_frame=sample).run()
    tracemalloc.stop()
    rss_after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"frames": frames, "traced_mb_at_1k": peaks[0] / 1e6, "traced_mb_at_10k": peaks[-1] / 1e6,
            "growth_mb_1k_to_10k": (peaks[-1] - peaks[0]) / 1e6,
            "max_rss_growth_mb": (rss_after - rss_before) / 1024, "target_growth_mb": 50.0}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        result = {"benchmark": "engine", "python": sys.version.split()[0]}
        result.update(overhead_per_node_frame(folder))
        result.update(recording_throughput(folder))
        result.update(memory_over_stream(folder))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
