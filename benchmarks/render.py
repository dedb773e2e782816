"""Speed of the rendered benchmark: frames/s rendering at 320×240 (one core) and decoding its mp4.

Prints one JSON object. Run: ``.venv/bin/python benchmarks/render.py [--frames N] [--clip NAME]``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import cv2

from plugins.dataset import render_clip, render_to_directory
from plugins.mocap import load_clip
from workbench.cli import native_stdout_to_stderr


def main() -> None:
    with native_stdout_to_stderr():  # pybullet prints on connect; stdout carries only the JSON
        result = measure()
    print(json.dumps(result))


def measure() -> dict:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--clip", default="walk")
    parser.add_argument("--size", default="320x240")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    cv2.setNumThreads(1)
    motion = load_clip(args.clip)

    start = time.perf_counter()
    for _ in render_clip(motion, size=size, frames=args.frames):
        pass
    render_seconds = time.perf_counter() - start

    start = time.perf_counter()
    for _ in render_clip(motion, size=size, frames=args.frames, texture=True, noise=4.0,
                         distractor=True, second_person="walk"):
        pass
    busy_seconds = time.perf_counter() - start

    with tempfile.TemporaryDirectory() as directory:
        out = Path(directory)
        start = time.perf_counter()
        render_to_directory(out, motion, size=size, frames=args.frames)
        write_seconds = time.perf_counter() - start
        capture = cv2.VideoCapture(str(out / "video.mp4"))
        start = time.perf_counter()
        decoded = 0
        while capture.read()[0]:
            decoded += 1
        decode_seconds = time.perf_counter() - start
        capture.release()

    return {
        "benchmark": "render",
        "clip": args.clip,
        "size": list(size),
        "frames": args.frames,
        "render_fps": round(args.frames / render_seconds, 1),
        "render_fps_two_people_texture_noise_distractor": round(args.frames / busy_seconds, 1),
        "render_and_write_fps": round(args.frames / write_seconds, 1),
        "decode_fps": round(decoded / decode_seconds, 1),
        "decoded_frames": decoded,
        "load_average": round(os.getloadavg()[0], 2),
        "target_render_fps": 50,
    }


if __name__ == "__main__":
    main()
