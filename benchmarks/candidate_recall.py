"""Recall of paper 000's candidate sets on rendered clips, detected against uniform; prints JSON.

For every clip × view, the clip is rendered by ``workbench dataset render`` into a temporary
directory (or read from ``--clips-dir/<clip>_<view>`` when it is there), decoded from its mp4, and
run through ``features.motion_energy`` (centred on each frame, as the upper-body pipelines have
it), ``features.face``, ``features.skin`` and both candidate nodes. A joint's candidate set is a
hit in a frame when one candidate lies within 0.5 × the truth upper-arm length (shoulder →
elbow, pixels, that frame, that side) of the truth: the design's PCK radius, so a hit is a state
from which inference can be right. Frames count when the joint is
visible and moves (at least ``--min-motion`` px since the previous frame); recall over all visible
frames is reported too. The girdle error is the distance of a shoulder to the truth in the same
upper-arm units: of the assumed girdle (the best-scored shoulder candidate) and of the nearest
girdle hypothesis.

Run: ``.venv/bin/python benchmarks/candidate_recall.py [--clips punch dance_a] [--views front left
right] [--frames 60] [--clips-dir DIR]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from plugins.candidates.detected import DetectedCandidates
from plugins.candidates.uniform import UniformCandidates
from plugins.dataset.commands import read_truth
from plugins.features.face import FaceTrack
from plugins.features.motion import MotionEnergy
from plugins.features.skin import Skin
from plugins.messages import Frame
from workbench import Context

ARMS = ("elbow_l", "elbow_r", "wrist_l", "wrist_r")
SHOULDERS = ("shoulder_l", "shoulder_r")


def clip_directory(root: Path, clips_dir: Path | None, clip: str, view: str, frames: int, size: tuple[int, int],
                   framing: str = "full") -> Path:
    """A rendered ``clip`` seen from ``view``: the cached one in ``clips_dir``, else rendered now."""
    if clips_dir is not None and (clips_dir / f"{clip}_{view}" / "truth.mcap").is_file():
        return clips_dir / f"{clip}_{view}"
    out = root / f"{clip}_{view}"
    # The CLI in a subprocess: pybullet writes to the C-level stdout, which must stay pure JSON.
    workbench = Path(sys.executable).with_name("workbench")
    subprocess.run(
        [str(workbench), "dataset", "render", "--clip", clip, "--view", view, "--frames", str(frames),
         "--size", "x".join(map(str, size)), "--framing", framing, "--out", str(out)],
        check=True, capture_output=True,
    )
    return out


def read_frames(path: Path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            capture.release()
            return frames
        frames.append(image)


def truth_arrays(directory: Path) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per joint, the truth positions (T×2) and visibility (T) of person 0."""
    poses = read_truth(directory / "truth.mcap")["pose2d"]
    names = ARMS + SHOULDERS
    points = {n: np.array([[p.people[0].joints[n].x, p.people[0].joints[n].y] for p in poses]) for n in names}
    visible = {n: np.array([p.people[0].joints[n].visible for p in poses]) for n in names}
    return points, visible


def run_candidates(frames: list[np.ndarray]) -> dict[str, list]:
    """Per strategy, the Candidates message of every frame, from one shared feature pass."""

    def make(cls):  # type: ignore[no-untyped-def]
        return cls(cls.Params(), Context(node_id=cls.name))

    # The motion energy centred on each frame, as the upper-body pipelines have it.
    motion = MotionEnergy(MotionEnergy.Params(align="centre"), Context(node_id=MotionEnergy.name))
    face, skin = make(FaceTrack), make(Skin)
    detected, uniform = make(DetectedCandidates), make(UniformCandidates)
    out: dict[str, list] = {"detected": [], "uniform": []}
    clip = [Frame(frame=t, image=image) for t, image in enumerate(frames)]
    window = motion.window()
    for t, frame in enumerate(clip):
        energy = motion.process(t, image=clip[max(0, t - window.before) : t + window.after + 1])["energy"]
        faces = face.process(t, image=frame)["faces"]
        blobs = skin.process(t, image=frame, faces=faces)["blobs"]
        out["detected"].append(detected.process(t, faces=faces, energy=energy, blobs=blobs)["candidates"])
        out["uniform"].append(uniform.process(t, image=frame, faces=faces)["candidates"])
    return out


def nearest_distances(candidates: list, joint: str, truth: np.ndarray) -> np.ndarray:
    """Per frame, the distance of the nearest candidate of ``joint`` to the truth (inf: none)."""
    distances = np.full(len(candidates), np.inf)
    for t, message in enumerate(candidates):
        points = message.joints[joint].points
        if len(points):
            distances[t] = np.linalg.norm(points - truth[t], axis=1).min()
    return distances


def share(hits: np.ndarray) -> float | None:
    return round(float(hits.mean()), 3) if len(hits) else None


def measure(directory: Path, min_motion: float) -> dict:
    frames = read_frames(directory / "video.mp4")
    points, visible = truth_arrays(directory)
    candidates = run_candidates(frames)
    upper_arm = {s: np.linalg.norm(points[f"elbow_{s}"] - points[f"shoulder_{s}"], axis=1) for s in "lr"}
    result: dict = {"frames": len(frames)}
    for strategy, messages in candidates.items():
        per_joint = {}
        for joint in ARMS:
            radius = 0.5 * upper_arm[joint[-1]]
            step = np.r_[0.0, np.linalg.norm(np.diff(points[joint], axis=0), axis=1)]
            moving = visible[joint] & (step >= min_motion) & (np.arange(len(frames)) > 0)
            hit = nearest_distances(messages, joint, points[joint]) <= radius
            per_joint[joint] = {
                "recall_moving": share(hit[moving]),
                "moving_frames": int(moving.sum()),
                "recall_visible": share(hit[visible[joint]]),
                "mean_candidates": round(float(np.mean([len(m.joints[joint].points) for m in messages])), 1),
            }
        result[strategy] = per_joint
    girdle = {}
    for joint in SHOULDERS:
        truth = points[joint]
        # The best-scored shoulder candidate is the assumed girdle (it fixes the person frame).
        assumed = np.array([m.joints[joint].points[0] if len(m.joints[joint].points) else (np.inf, np.inf) for m in candidates["detected"]])
        error = np.linalg.norm(assumed - truth, axis=1) / upper_arm[joint[-1]]
        nearest = nearest_distances(candidates["detected"], joint, truth) / upper_arm[joint[-1]]
        girdle[joint] = {
            "assumed_median_error_upper_arms": round(float(np.median(error)), 3),
            "assumed_within_half_upper_arm": share(error <= 0.5),
            "nearest_hypothesis_within_half_upper_arm": share(nearest <= 0.5),
            "mean_candidates": round(float(np.mean([len(m.joints[joint].points) for m in candidates["detected"]])), 1),
        }
    result["girdle"] = girdle
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="+", default=["punch", "dance_a"])
    parser.add_argument("--views", nargs="+", default=["front", "left", "right"])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--min-motion", type=float, default=1.0, help="least truth step of a moving joint, px")
    parser.add_argument("--clips-dir", type=Path, help="reuse <clip>_<view>/ renders found here")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for clip in args.clips:
            for view in args.views:
                directory = clip_directory(Path(tmp), args.clips_dir, clip, view, args.frames, size)  # type: ignore[arg-type]
                results[f"{clip}/{view}"] = measure(directory, args.min_motion)
    print(json.dumps({"benchmark": "candidate_recall", "size": args.size, "radius": "0.5 upper arm", "clips": results}, indent=2))


if __name__ == "__main__":
    main()
