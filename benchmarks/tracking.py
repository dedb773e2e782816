"""Speed of paper 001's image module: silhouette hints + tracking on the real clip, and the
simulated detector's throughput. Prints one JSON object.

    .venv/bin/python benchmarks/tracking.py [--frames 100]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from plugins.hints.silhouette import SilhouetteHints
from plugins.hints.simulated import SimulatedHints
from plugins.hints.track import TrackHints
from plugins.messages import JOINTS, Frame, Joint2D, Person2D, Pose2D
from workbench import Context

REAL_CLIP = (
    Path(__file__).resolve().parents[1]
    / ".."
    / "shared"
    / "data"
    / "real"
    / "openpose"
    / "video.avi"
)
SIZE = (640, 360)


def silhouette_and_tracking(frames: int) -> dict:
    if not REAL_CLIP.exists():
        return {"skipped": f"real clip not found at {REAL_CLIP}"}
    capture = cv2.VideoCapture(str(REAL_CLIP))
    images = []
    while len(images) < frames:
        ok, image = capture.read()
        if not ok:
            break
        images.append(cv2.resize(image, SIZE, interpolation=cv2.INTER_AREA))
    capture.release()
    hints = SilhouetteHints(SilhouetteHints.Params(), Context(node_id="silhouette"))
    tracker = TrackHints(TrackHints.Params(), Context(node_id="track"))
    silhouette_seconds = tracking_seconds = 0.0
    track_lengths: dict[int, int] = {}
    for t, image in enumerate(images):
        start = time.perf_counter()
        found = hints.process(t, image=Frame(image=image))["hints"]
        middle = time.perf_counter()
        tracked = tracker.process(t, hints=found)["hints"]
        silhouette_seconds += middle - start
        tracking_seconds += time.perf_counter() - middle
        for person in tracked.people:
            track_lengths[person.id] = track_lengths.get(person.id, 0) + 1
    total = silhouette_seconds + tracking_seconds
    return {
        "clip": "openpose/video.avi",
        "size": f"{SIZE[0]}x{SIZE[1]}",
        "frames": len(images),
        "frames_per_s": round(len(images) / total, 2),
        "silhouette_ms_per_frame": round(1e3 * silhouette_seconds / len(images), 2),
        "tracking_ms_per_frame": round(1e3 * tracking_seconds / len(images), 3),
        "tracks": len(track_lengths),
        "tracks_of_30_frames_or_more": sum(length >= 30 for length in track_lengths.values()),
    }


def simulated_detector(messages: int, people: int = 3) -> dict:
    rng = np.random.default_rng(0)
    poses = [
        Pose2D(
            people=[
                Person2D(
                    id=k,
                    joints={
                        name: Joint2D(x=float(x), y=float(y), visible=bool(v))
                        for name, (x, y), v in zip(
                            JOINTS,
                            rng.uniform(0, 400, (len(JOINTS), 2)),
                            rng.random(len(JOINTS)) > 0.2,
                            strict=True,
                        )
                    },
                )
                for k in range(people)
            ]
        )
        for _ in range(50)
    ]
    node = SimulatedHints(SimulatedHints.Params(seed=1), Context(node_id="simulated"))
    start = time.perf_counter()
    for t in range(messages):
        node.process(t, pose=poses[t % len(poses)])
    seconds = time.perf_counter() - start
    return {
        "people_per_message": people,
        "messages": messages,
        "messages_per_s": round(messages / seconds, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100, help="real-clip frames to process")
    parser.add_argument("--messages", type=int, default=2000, help="simulated-detector messages")
    args = parser.parse_args()
    print(
        json.dumps(
            {
                "benchmark": "tracking",
                "silhouette_tracking": silhouette_and_tracking(args.frames),
                "simulated_detector": simulated_detector(args.messages),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
