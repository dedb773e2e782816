"""Recording benchmark: MCAP write and read-back throughput for small messages and image payloads.

Prints one JSON object. Run: ``.venv/bin/python benchmarks/recording.py [--quick]``.

Two workloads, each written with the default chunk size and a 1 s flush interval, then read back
with typed decoding:

- ``small``: a 15-joint 2D pose per frame (about 0.9 kB of JSON) — what most channels carry.
- ``image``: a ``foxglove.CompressedImage`` whose payload is 76,800 random bytes, the size of an
  uncompressed-PNG 320×240 8-bit frame (random bytes also defeat zstd, the worst case).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar

import numpy as np

from workbench import foxglove as fx
from workbench.messages import ArrayOf, Message
from workbench.recording import Recorder, Recording

JOINTS = 15
IMAGE_BYTES = 320 * 240


class BenchPose(Message):
    type_name: ClassVar[str] = "bench.Pose2D"
    xy: ArrayOf("float32", shape="J×2")  # type: ignore[valid-type]
    confidence: ArrayOf("float32", shape="J")  # type: ignore[valid-type]
    visible: list[bool]


def small_message(frame: int, rng: np.random.Generator) -> Message:
    return BenchPose(
        frame=frame,
        xy=rng.uniform(0, 320, (JOINTS, 2)).astype(np.float32),
        confidence=rng.uniform(0, 1, JOINTS).astype(np.float32),
        visible=[True] * JOINTS,
    )


def image_message(frame: int, rng: np.random.Generator) -> Message:
    return fx.CompressedImage(
        frame=frame, timestamp=fx.Time.from_ns(frame * 40_000_000), frame_id="camera",
        data=rng.bytes(IMAGE_BYTES), format="png",
    )


def measure(
    folder: Path, name: str, make: Callable[[int, np.random.Generator], Message], count: int
) -> dict[str, float]:
    rng = np.random.default_rng(0)
    messages = [make(frame, rng) for frame in range(count)]
    payload_bytes = sum(len(m.encode()) for m in messages)
    path = folder / f"{name}.mcap"

    start = time.perf_counter()
    with Recorder(path) as recorder:
        for message in messages:
            recorder.write(f"/{name}/out", message, message.frame * 40_000_000)
    write_seconds = time.perf_counter() - start

    start = time.perf_counter()
    with Recording(path, {type(messages[0]).type_name: type(messages[0])}) as recording:
        read = sum(1 for _ in recording.messages())
    read_seconds = time.perf_counter() - start
    assert read == count

    return {
        "messages": count,
        "json_bytes_per_message": payload_bytes / count,
        "file_bytes": path.stat().st_size,
        "write_messages_per_s": count / write_seconds,
        "write_mb_per_s": payload_bytes / 1e6 / write_seconds,
        "read_messages_per_s": count / read_seconds,
        "read_mb_per_s": payload_bytes / 1e6 / read_seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer messages (a smoke run)")
    args = parser.parse_args()
    scale = 10 if args.quick else 1
    with tempfile.TemporaryDirectory() as directory:
        folder = Path(directory)
        result = {
            "python": sys.version.split()[0],
            "small": measure(folder, "small", small_message, 20_000 // scale),
            "image": measure(folder, "image", image_message, 1_000 // scale),
        }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
