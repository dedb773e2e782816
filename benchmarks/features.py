"""Frames per second of paper 000's features and candidates at 320×240, both strategies (JSON).

One core (``cv2.setNumThreads(1)``). The clip is a synthetic figure (a skin-coloured head over a
torso whose arm swings: the renderer's look, without pybullet), or with ``--clip DIR`` the
``video.mp4`` of a ``workbench dataset render`` folder. Besides the totals, each node's mean
milliseconds per frame.

Run: ``.venv/bin/python benchmarks/features.py [--clip DIR] [--frames N]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from plugins.candidates.detected import DetectedCandidates
from plugins.candidates.uniform import UniformCandidates
from plugins.features.face import FaceTrack
from plugins.features.motion import MotionEnergy
from plugins.features.skin import Skin
from plugins.messages import Frame
from workbench import Context

SKIN_BGR = (128, 163, 222)


def synthetic_clip(frames: int = 60, size: tuple[int, int] = (320, 240)) -> list[np.ndarray]:
    """A skin-coloured head over a torso whose arm swings: the renderer's look, without pybullet."""
    width, height = size
    clip = []
    for t in range(frames):
        image = np.full((height, width, 3), (150, 145, 140), np.uint8)
        cv2.circle(image, (160, 70), 9, SKIN_BGR, -1)
        cv2.rectangle(image, (145, 85), (175, 140), (160, 80, 40), -1)
        angle = np.radians(200 + 120 * np.sin(t / 6))
        elbow = (int(175 + 22 * np.cos(angle)), int(90 - 22 * np.sin(angle)))
        cv2.line(image, (175, 90), elbow, (160, 80, 40), 6)
        cv2.circle(image, elbow, 4, SKIN_BGR, -1)
        clip.append(image)
    return clip


def video_clip(directory: Path, frames: int) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(directory / "video.mp4"))
    clip = []
    while len(clip) < frames:
        ok, image = capture.read()
        if not ok:
            break
        clip.append(image)
    capture.release()
    if not clip:
        raise SystemExit(f"cannot read {directory / 'video.mp4'}")
    return clip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clip", type=Path, help="a rendered dataset folder (default: synthetic)")
    parser.add_argument("--frames", type=int, default=120)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    clip = video_clip(args.clip, args.frames) if args.clip else synthetic_clip(args.frames)

    def make(cls):  # type: ignore[no-untyped-def]
        return cls(cls.Params(), Context(node_id=cls.name))

    results = {}
    for strategy in ("detected", "uniform"):
        motion, face, skin = make(MotionEnergy), make(FaceTrack), make(Skin)
        candidates = make(DetectedCandidates) if strategy == "detected" else make(UniformCandidates)
        seconds = dict.fromkeys(("motion", "face", "skin", "candidates"), 0.0)
        for t, image in enumerate(clip):
            frame = Frame(frame=t, image=image)
            start = time.perf_counter()
            energy = motion.process(t, image=[frame])["energy"]  # trailing: the node keeps the frames before
            after_motion = time.perf_counter()
            faces = face.process(t, image=frame)["faces"]
            after_face = time.perf_counter()
            blobs = skin.process(t, image=frame, faces=faces)["blobs"]
            after_skin = time.perf_counter()
            if strategy == "detected":
                candidates.process(t, faces=faces, energy=energy, blobs=blobs)
            else:
                candidates.process(t, image=frame, faces=faces)
            end = time.perf_counter()
            seconds["motion"] += after_motion - start
            seconds["face"] += after_face - after_motion
            seconds["skin"] += after_skin - after_face
            seconds["candidates"] += end - after_skin
        features_s = seconds["motion"] + seconds["face"] + seconds["skin"]
        results[strategy] = {
            "features_fps": round(len(clip) / features_s, 1),
            "candidates_fps": round(len(clip) / seconds["candidates"], 1),
            "total_fps": round(len(clip) / (features_s + seconds["candidates"]), 1),
            "ms_per_frame": {node: round(1000 * s / len(clip), 2) for node, s in seconds.items()},
        }
    print(json.dumps({
        "benchmark": "features", "clip": str(args.clip or "synthetic"), "size": "x".join(map(str, clip[0].shape[1::-1])),
        "frames": len(clip), **results,
    }, indent=2))


if __name__ == "__main__":
    main()
