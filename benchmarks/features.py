"""Frames per second of paper 000's features and candidates at 320×240, both strategies (JSON)."""

from __future__ import annotations

import json
import time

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


def main() -> None:
    clip = synthetic_clip()

    def make(cls):  # type: ignore[no-untyped-def]
        return cls(cls.Params(), Context(node_id=cls.name))

    results = {}
    for strategy in ("detected", "uniform"):
        motion, face, skin = make(MotionEnergy), make(FaceTrack), make(Skin)
        candidates = make(DetectedCandidates) if strategy == "detected" else make(UniformCandidates)
        features_s = candidates_s = 0.0
        for t, image in enumerate(clip):
            frame = Frame(frame=t, image=image)
            start = time.perf_counter()
            energy = motion.process(t, image=frame)["energy"]
            faces = face.process(t, image=frame)["faces"]
            blobs = skin.process(t, image=frame, faces=faces)["blobs"]
            middle = time.perf_counter()
            if strategy == "detected":
                candidates.process(t, faces=faces, energy=energy, blobs=blobs)
            else:
                candidates.process(t, image=frame, faces=faces)
            candidates_s += time.perf_counter() - middle
            features_s += middle - start
        results[strategy] = {
            "features_fps": round(len(clip) / features_s, 1),
            "candidates_fps": round(len(clip) / candidates_s, 1),
            "total_fps": round(len(clip) / (features_s + candidates_s), 1),
        }
    print(json.dumps({"benchmark": "features", "size": "320x240", "frames": len(clip), **results}, indent=2))


if __name__ == "__main__":
    main()
