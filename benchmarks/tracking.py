"""Paper 001's image module on the real clip: silhouette hints + tracking, speed and track quality,
and the simulated detector's throughput. Prints one JSON object.

    .venv/bin/python benchmarks/tracking.py [--frames 150] [--actions]

Track quality is measured against the clip's main pedestrians, whose boxes were read by eye off
keyframes (``PEDESTRIANS``) and interpolated in the stabilised frame between them: per pedestrian,
the share of frames a track covers them (IoU ≥ 0.3) and how many distinct ids do. With
``--actions``, the ragdoll and HMM label the tracks and the labels are compared with what each
pedestrian does by eye. The nodes run with the params ``pipelines/ragdoll_action_video.yaml``
gives them.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import yaml

from plugins.hints.silhouette import SilhouetteHints
from plugins.hints.simulated import SimulatedHints
from plugins.hints.track import TrackHints, box_iou
from plugins.messages import JOINTS, BodyPartHints, Frame, Joint2D, Person2D, Pose2D
from workbench import Context

ROOT = Path(__file__).resolve().parents[1]
PIPELINE = ROOT / "pipelines" / "ragdoll_action_video.yaml"
REAL_CLIP = (
    ROOT
    / ".."
    / "shared"
    / "data"
    / "real"
    / "openpose"
    / "video.avi"
)
SIZE = (640, 360)
FPS = 50
PEDESTRIANS = {
    # What each does, by eye, and their box in image pixels (x0, y0, x1, y1) at 640x360 by frame,
    # read off the frames by eye. The hugging couple is one box: one blob until they part at
    # ~110. Left out: the distant crowd. The white-bag man walks until ~25, then stands.
    "white-bag man": ("stand", {0: (178, 25, 215, 150), 15: (223, 79, 280, 200),
                                45: (237, 63, 287, 190), 75: (247, 77, 287, 203),
                                105: (263, 73, 300, 203), 135: (280, 83, 313, 217)}),
    "woman, light bag": ("walk", {0: (119, 40, 160, 147), 15: (152, 97, 197, 203),
                                  45: (128, 80, 175, 200), 75: (100, 97, 143, 223),
                                  105: (60, 97, 117, 233), 135: (40, 100, 87, 243)}),
    "woman, red bag": ("walk", {45: (163, 83, 200, 187), 75: (150, 97, 200, 200),
                                105: (163, 93, 213, 203), 135: (177, 100, 227, 217)}),
    "backpack man, left": ("walk", {105: (0, 70, 33, 210), 135: (17, 70, 63, 227)}),
    "man, right": ("stand", {15: (553, 73, 580, 147), 45: (550, 63, 573, 137),
                             75: (533, 83, 560, 150), 105: (550, 80, 570, 147),
                             135: (567, 93, 593, 163)}),
    "hugging couple": ("stand", {0: (280, 13, 353, 197), 15: (320, 73, 397, 250),
                                 45: (323, 60, 393, 243), 75: (310, 73, 383, 260),
                                 105: (327, 67, 407, 263)}),
}


def pipeline_params(node_id: str) -> dict:
    """The params the video pipeline gives one of its nodes, so the benchmark runs what it runs."""
    nodes = yaml.safe_load(PIPELINE.read_text())["nodes"]
    return dict(next(node for node in nodes if node["id"] == node_id).get("params", {}))


def read_clip(frames: int) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(REAL_CLIP))
    images = []
    while len(images) < frames:
        ok, image = capture.read()
        if not ok:
            break
        images.append(cv2.resize(image, SIZE, interpolation=cv2.INTER_AREA))
    capture.release()
    return images


def pedestrian_boxes(keys: dict[int, tuple], to_reference: list[np.ndarray]) -> dict[int, np.ndarray]:
    """A pedestrian's (x, y, w, h) per frame in the stabilised frame, linear between keyframes."""
    times = sorted(t for t in keys if t < len(to_reference))
    corners = {}
    for t in times:
        x0, y0, x1, y1 = keys[t]
        square = np.array([[[x0, y0], [x1, y0], [x0, y1], [x1, y1]]], dtype=np.float64)
        moved = cv2.perspectiveTransform(square, to_reference[t])[0]
        corners[t] = np.concatenate([moved.min(axis=0), moved.max(axis=0)])
    boxes = {}
    for a, b in zip(times, times[1:], strict=False):
        for t in range(a, b + 1):
            low_high = corners[a] + (t - a) / (b - a) * (corners[b] - corners[a])
            boxes[t] = np.concatenate([low_high[:2], low_high[2:] - low_high[:2]])
    return boxes


def pedestrian_tracks(
    tracked: list[dict[int, np.ndarray]], to_reference: list[np.ndarray]
) -> dict[str, dict[int, int | None]]:
    """Per pedestrian and frame they are visible in: the id of the track covering them (the
    best IoU, at least 0.3), or None."""
    found: dict[str, dict[int, int | None]] = {}
    for name, (_, keys) in PEDESTRIANS.items():
        found[name] = {}
        for t, box in pedestrian_boxes(keys, to_reference).items():
            track_ids = list(tracked[t])
            overlap = box_iou(box[None], np.array([tracked[t][i] for i in track_ids]).reshape(-1, 4))
            best = int(np.argmax(overlap[0])) if track_ids else 0
            found[name][t] = track_ids[best] if track_ids and overlap[0, best] >= 0.3 else None
    return found


def coverage_report(found: dict[str, dict[int, int | None]]) -> dict:
    covered = {name: [i for i in frames.values() if i is not None] for name, frames in found.items()}
    seen = [len(set(ids)) for ids in covered.values() if ids]
    return {
        "pedestrians": {
            name: f"{len(covered[name])}/{len(frames)} frames, {len(set(covered[name]))} ids"
            for name, frames in found.items()
        },
        "pedestrian_coverage": round(
            sum(map(len, covered.values())) / sum(map(len, found.values())), 2
        ),
        "ids_per_covered_pedestrian": round(float(np.mean(seen)), 2) if seen else None,
    }


def action_report(
    messages: list[BodyPartHints], found: dict[str, dict[int, int | None]]
) -> dict:
    """The video pipeline's pybullet ragdoll and HMM on the tracked hints: the walk share (what
    the pipeline test asserts on its first 60 frames) and the labels of the pedestrians whose
    action was read by eye."""
    # Imported here: pybullet and the motion database load only when --actions asks for them.
    from plugins.action.hmm import ActionHMM
    from plugins.ragdoll.nodes import PybulletRagdollNode

    ragdoll = PybulletRagdollNode(
        PybulletRagdollNode.Params(**pipeline_params("ragdoll")), Context(node_id="ragdoll")
    )
    hmm = ActionHMM(ActionHMM.Params(**pipeline_params("labels")), Context(node_id="labels"))
    labels: dict[tuple[int, int], str] = {}
    for t, hints in enumerate(messages):
        action = hmm.process(t, action=ragdoll.process(t, hints=hints)["action"])["action"]
        labels.update({(t, person.id): person.label for person in action.people})

    def walk_share(frames: int) -> float:
        early = [label for (t, _), label in labels.items() if t < frames]
        return round(early.count("walk") / max(len(early), 1), 3)

    by_eye = {}
    for name, frames in found.items():
        truth = PEDESTRIANS[name][0]
        got = Counter(labels[t, i] for t, i in frames.items() if (t, i) in labels)
        by_eye[name] = f"{truth}: {got[truth]}/{sum(got.values())} " + " ".join(
            f"{label} {count}" for label, count in sorted(got.items())
        )
    agree = sum(
        labels.get((t, i)) == PEDESTRIANS[name][0]
        for name, frames in found.items()
        for t, i in frames.items()
        if (t, i) in labels
    )
    labelled = sum((t, i) in labels for frames in found.values() for t, i in frames.items())
    return {
        "walk_share": walk_share(len(messages)),
        "walk_share_first_60_frames": walk_share(60),
        "labelled_person_frames": len(labels),
        "pedestrian_labels": by_eye,
        "agreement_with_eye": round(agree / max(labelled, 1), 2),
    }


def box_travel(tracked: list[dict[int, np.ndarray]], window: int = 20) -> float:
    """Median speed of the tracked boxes' centres over ``window`` frames, in box heights per s.

    A ragdoll-free reading of what the hints tell the action classifier: pedestrians walk at
    about 0.5-1.5 statures/s; fragments and jumps between bodies read as a run.
    """
    speeds = []
    for t in range(window, len(tracked)):
        for track_id, box in tracked[t].items():
            before = tracked[t - window].get(track_id)
            if before is not None:
                shift = (box[:2] + box[2:] / 2) - (before[:2] + before[2:] / 2)
                speeds.append(np.linalg.norm(shift) / box[3] * FPS / window)
    return float(np.median(speeds)) if speeds else float("nan")


def height_jitter(tracked: list[dict[int, np.ndarray]]) -> float:
    """Median relative change of a track's box height from one frame to the next.

    The ragdoll reads a person's distance from their apparent height, so this is the depth noise
    the hints feed it: 5% of 20 m is a metre a frame.
    """
    changes = [
        abs(box[3] - tracked[t - 1][track_id][3]) / box[3]
        for t in range(1, len(tracked))
        for track_id, box in tracked[t].items()
        if track_id in tracked[t - 1]
    ]
    return float(np.median(changes)) if changes else float("nan")


def silhouette_and_tracking(frames: int, actions: bool) -> dict:
    if not REAL_CLIP.exists():
        return {"skipped": f"real clip not found at {REAL_CLIP}"}
    images = read_clip(frames)
    hints = SilhouetteHints(SilhouetteHints.Params(**pipeline_params("parts")), Context(node_id="parts"))
    tracker = TrackHints(TrackHints.Params(**pipeline_params("tracks")), Context(node_id="tracks"))
    silhouette_seconds = tracking_seconds = 0.0
    tracked: list[dict[int, np.ndarray]] = []
    messages = []
    to_reference = []
    for t, image in enumerate(images):
        start = time.perf_counter()
        found = hints.process(t, image=Frame(image=image))["hints"]
        middle = time.perf_counter()
        messages.append(tracker.process(t, hints=found)["hints"])
        silhouette_seconds += middle - start
        tracking_seconds += time.perf_counter() - middle
        tracked.append({person.id: np.asarray(person.box) for person in messages[-1].people})
        to_reference.append(hints.background.to_reference.copy())
    lengths = Counter(track_id for frame in tracked for track_id in frame)
    found = pedestrian_tracks(tracked, to_reference)
    total = silhouette_seconds + tracking_seconds
    return {
        "clip": "openpose/video.avi",
        "size": f"{SIZE[0]}x{SIZE[1]}",
        "frames": len(images),
        "frames_per_s": round(len(images) / total, 2),
        "silhouette_ms_per_frame": round(1e3 * silhouette_seconds / len(images), 2),
        "tracking_ms_per_frame": round(1e3 * tracking_seconds / len(images), 3),
        "tracks": len(lengths),
        "tracks_of_30_frames_or_more": sum(length >= 30 for length in lengths.values()),
        "tracked_person_frames": sum(lengths.values()),
        "box_travel_heights_per_s": round(box_travel(tracked), 2),
        "box_height_jitter": round(height_jitter(tracked), 3),
        **coverage_report(found),
        **({"actions": action_report(messages, found)} if actions else {}),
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
    parser.add_argument("--frames", type=int, default=150, help="real-clip frames to process")
    parser.add_argument("--messages", type=int, default=2000, help="simulated-detector messages")
    parser.add_argument(
        "--actions", action="store_true", help="also label the tracks with the ragdoll (slow)"
    )
    args = parser.parse_args()
    print(
        json.dumps(
            {
                "benchmark": "tracking",
                "silhouette_tracking": silhouette_and_tracking(args.frames, args.actions),
                "simulated_detector": simulated_detector(args.messages),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
