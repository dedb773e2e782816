"""Speed: frames per second end to end and per node, from the recorded ``/<node>/_timing`` channels."""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from workbench import Timing
from workbench.compare import Metric, Score, Series, Stream


def frames_per_second(frames: int, seconds: float) -> float:
    """Frames processed per second of recorded node time (NaN when nothing was timed).

    >>> frames_per_second(10, 0.5)
    20.0
    """
    return frames / seconds if seconds > 0 else float("nan")


class Speed(Metric):
    """Frames/s of each node and of the whole pipeline.

    End to end is the frame count over the sum of every node's time: what a serial executor would
    achieve, and a bound on a parallel one.
    """

    name: ClassVar[str] = "speed"
    title: ClassVar[str] = "Speed"
    run_type: ClassVar[str] = Timing.type_name

    def accepts(self, topic: str, schema_name: str) -> bool:
        return schema_name == self.run_type and topic.endswith("/_timing")

    def evaluate(self, run: Mapping[str, Stream], truth: Stream | None, frames: np.ndarray) -> list[Score]:
        per_frame = np.zeros(len(frames))
        position = {f: i for i, f in enumerate(frames.tolist())}
        per_node: dict[str, tuple[int, float]] = {}
        for topic, stream in sorted(run.items()):
            timings = [m for m in stream.messages.values() if isinstance(m, Timing)]
            node = timings[0].node if timings else topic.strip("/").split("/")[0]
            per_node[node] = (len(timings), sum(t.seconds for t in timings))
            for t in timings:
                per_frame[position[t.frame]] += t.seconds
        total = float(per_frame.sum())
        summary = {
            "fps": frames_per_second(len(frames), total),
            "seconds": total,
            **{f"fps.{node}": frames_per_second(n, s) for node, (n, s) in per_node.items()},
        }
        return [
            Score(
                metric=self.name,
                topic="",
                summary=summary,
                per_frame={"milliseconds": Series(frames, per_frame * 1000.0, "ms per frame, all nodes")},
                details={"node_seconds": {node: s for node, (_, s) in per_node.items()}},
                lower_is_better=frozenset({"seconds"}),
            )
        ]
