"""Where the true shoulders lie under the head box, on the training renders; prints JSON.

The shoulder girdle is assumed from the face or head box (:mod:`plugins.candidates.girdle`): the
shoulders ``drop`` box heights below the box centre, ``half_width`` box widths either side of it,
and an upper arm ``upper_arm`` box heights long. This measures the three on rendered clips: each
clip × view is rendered (or read from ``--clips-dir/<clip>_<view>``), decoded, and run through
``features.face``; per frame with a box, the true shoulders' midpoint drop, their half distance
across and the true upper arm are taken in units of the box. Reported per view and box kind, over
the upright frames that face the camera — the assumption's own case: true shoulders more than 0.2
box heights below the centre, and each more than 0.5 box widths from the midline in the front
view (0.25 in the turned views) — the medians and how many frames they count, beside the
constants in use. Training clips only by default, so that a constant chosen here never saw the
held-out clips.

Run: ``.venv/bin/python benchmarks/girdle_proportions.py [--clips walk run ...] [--views front left
right] [--frames 90] [--framing upper] [--clips-dir DIR]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from candidate_recall import clip_directory, read_frames, truth_arrays

from plugins.candidates.girdle import GIRDLE_PROPORTIONS
from plugins.features.face import FaceTrack
from plugins.inference.priors import TRAINING_CLIPS
from plugins.messages import Frame
from workbench import Context

PROPORTIONS = ("drop", "half_width", "upper_arm")
"""The three of :data:`~plugins.candidates.girdle.GIRDLE_PROPORTIONS`, in its order."""

UPRIGHT_DROP = 0.2
FACING_HALF_WIDTH = {"front": 0.5, "left": 0.25, "right": 0.25}


def box_proportions(directory: Path) -> dict[str, np.ndarray]:
    """Per box kind, one row per frame with a box: (drop, half width, upper arm) in box units."""
    points, _ = truth_arrays(directory)
    face = FaceTrack(FaceTrack.Params(), Context(node_id=FaceTrack.name))
    rows: dict[str, list[list[float]]] = {}
    for t, image in enumerate(read_frames(directory / "video.mp4")):
        faces = face.process(t, image=Frame(frame=t, image=image))["faces"].faces
        if not faces:
            continue
        box = faces[0]
        cy = box.y + box.h / 2
        left, right = points["shoulder_l"][t], points["shoulder_r"][t]
        upper_arm = np.mean([np.linalg.norm(points[f"elbow_{s}"][t] - points[f"shoulder_{s}"][t]) for s in "lr"])
        # The person's own left shoulder is on the image right when they face the camera.
        rows.setdefault(box.encloses, []).append(
            [((left[1] + right[1]) / 2 - cy) / box.h, (left[0] - right[0]) / 2 / box.w, upper_arm / box.h]
        )
    return {kind: np.array(values) for kind, values in rows.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="+", default=list(TRAINING_CLIPS))
    parser.add_argument("--views", nargs="+", default=["front", "left", "right"])
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--framing", choices=("full", "upper"), default="upper")
    parser.add_argument("--clips-dir", type=Path,
                        help="reuse <clip>_<view>/ renders found here (rendered with the --framing asked for)")
    args = parser.parse_args()
    report: dict[str, object] = {"benchmark": "girdle_proportions", "clips": args.clips,
                                 "in_use": {kind: dict(zip(PROPORTIONS, values, strict=True))
                                            for kind, values in GIRDLE_PROPORTIONS.items()}}
    with tempfile.TemporaryDirectory() as scratch:
        for view in args.views:
            by_kind: dict[str, list[np.ndarray]] = {}
            for clip in args.clips:
                directory = clip_directory(Path(scratch), args.clips_dir, clip, view, args.frames, (320, 240),
                                           args.framing)
                for kind, rows in box_proportions(directory).items():
                    by_kind.setdefault(kind, []).append(rows)
            per_kind = {}
            for kind, parts in by_kind.items():
                rows = np.concatenate(parts)
                upright = rows[(rows[:, 0] > UPRIGHT_DROP) & (rows[:, 1] > FACING_HALF_WIDTH.get(view, 0.5))]
                per_kind[kind] = {
                    "frames": len(rows), "upright_frames": len(upright),
                    **{name: round(float(np.median(upright[:, k])), 3) if len(upright) else None
                       for k, name in enumerate(PROPORTIONS)},
                }
            report[view] = per_kind
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
