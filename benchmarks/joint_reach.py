"""How far the arm joints lie from the face-assumed shoulder, on the training clips; prints JSON.

``candidates.uniform`` gives each elbow the grid points within ``elbow_reach_of_upper_arm`` of its
own assumed shoulder and each wrist those within ``reach_of_upper_arm``; this measures what such
discs hold, beside the box of both shoulders grown by ``--box-reach`` upper arms (the region both
wrists shared until the wrists had discs of their own: 2.6). For every clip × view (rendered as ``candidate_recall`` does, or read from ``--clips-dir``)
``features.face`` runs on the decoded video and each frame's girdle (``face_girdle``, the view the
face implies) gives both assumed shoulders. Per joint: the distance of the truth from its side's
assumed shoulder in the girdle's upper arms, and the share of frames within each radius, over
the frames whose assumed shoulder is within 0.5 truth upper arms of the true one (otherwise no
arm state can be right anyway) and over all frames with a face; the share inside the box is
reported beside them. Training clips only by default: a region chosen here never saw the
held-out clips.

Run: ``.venv/bin/python benchmarks/joint_reach.py [--clips walk run ...] [--views front left
right] [--frames 60] [--clips-dir DIR] [--box-reach 2.6]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from candidate_recall import clip_directory, read_frames, truth_arrays

from plugins.candidates.girdle import face_girdle
from plugins.candidates.uniform import UniformParams, region_of_interest
from plugins.features.face import FaceTrack
from plugins.inference.priors import TRAINING_CLIPS
from plugins.messages import Frame
from workbench import Context

RADII = (1.6, 1.8, 2.0, 2.2, 2.4, 2.6, 2.8, 3.0)
"""Upper arms."""


def reaches(directory: Path, reach: float) -> dict[str, list[tuple[float, bool, bool]]]:
    """Per joint kind (elbow, wrist), each sided frame with a face: (distance from the assumed
    shoulder in upper arms, whether that shoulder is sound, whether the truth is in the box)."""
    frames = read_frames(directory / "video.mp4")
    points, _ = truth_arrays(directory)
    face = FaceTrack(FaceTrack.Params(), Context(node_id="face"))
    out: dict[str, list[tuple[float, bool, bool]]] = {"elbow": [], "wrist": []}
    for t, image in enumerate(frames[: len(points["elbow_l"])]):
        faces = face.process(t, image=Frame(frame=t, image=image))["faces"]
        if not faces.faces:
            continue
        girdle = face_girdle(faces.faces[0], None)
        x0, y0, x1, y1 = region_of_interest(girdle, reach, (image.shape[1], image.shape[0]))
        for side in "lr":
            shoulder = girdle.shoulder(side)
            upper_arm = np.linalg.norm(points[f"elbow_{side}"][t] - points[f"shoulder_{side}"][t])
            sound = bool(np.linalg.norm(points[f"shoulder_{side}"][t] - shoulder) <= 0.5 * upper_arm)
            for kind in out:
                x, y = points[f"{kind}_{side}"][t]
                distance = float(np.hypot(x - shoulder[0], y - shoulder[1]) / girdle.upper_arm)
                out[kind].append((distance, sound, bool(x0 <= x <= x1 and y0 <= y <= y1)))
    return out


def summary(rows: list[tuple[float, bool, bool]]) -> dict[str, object]:
    distance, sound, boxed = (np.array(column) for column in zip(*rows, strict=True))
    return {
        "frames": len(distance),
        "sound_girdle_share": round(float(sound.mean()), 3),
        "sound_girdle": {
            "in_box": round(float(boxed[sound].mean()), 4),
            "within": {str(r): round(float((distance[sound] <= r).mean()), 4) for r in RADII},
        },
        "all_frames": {
            "in_box": round(float(boxed.mean()), 4),
            "within": {str(r): round(float((distance <= r).mean()), 4) for r in RADII},
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="+", default=list(TRAINING_CLIPS))
    parser.add_argument("--views", nargs="+", default=["front", "left", "right"])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--clips-dir", type=Path, help="reuse <clip>_<view>/ renders found here")
    parser.add_argument("--box-reach", type=float, default=UniformParams().reach_of_upper_arm,
                        help="the box: both shoulders grown by this many upper arms")
    args = parser.parse_args()
    rows: dict[str, list[tuple[float, bool, bool]]] = {"elbow": [], "wrist": []}
    with tempfile.TemporaryDirectory() as tmp:
        for clip in args.clips:
            for view in args.views:
                directory = clip_directory(Path(tmp), args.clips_dir, clip, view, args.frames, (320, 240))
                for kind, found in reaches(directory, args.box_reach).items():
                    rows[kind] += found
    print(json.dumps({"benchmark": "joint_reach", "clips": args.clips, "views": args.views,
                      "unit": "upper arms of the face girdle", "box_reach": args.box_reach,
                      **{kind: summary(found) for kind, found in rows.items()}}, indent=2))


if __name__ == "__main__":
    main()
