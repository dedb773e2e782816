"""``workbench import keypoints``: another tool's per-frame 2D keypoints as a recording of Pose2D.

So ``compare`` can score a run against MoveNet, BlazePose or a COCO annotation on a real clip.
COCO's 17 keypoints map onto the design's joint vocabulary as follows:

- ``left_shoulder`` → ``shoulder_l`` and so on for shoulders, elbows, wrists, hips, knees, ankles
  (COCO's left is the person's own left, as ours is);
- ``neck`` = the midpoint of the two shoulders, ``pelvis`` = the midpoint of the two hips;
- ``head`` = the nose, or the midpoint of the ears when the nose is missing;
- eyes and ears are dropped (we have no such joints).

A derived joint exists only when all its parts do; its confidence is the least of theirs and it
is visible only when they all are.

Accepted input: a JSON list with one entry per frame, each entry one person or a list of people,
a person being any of

- ``{name: {x, y[, score]}}`` (tfjs-models' test files),
- ``[{name, x, y[, score]}, ...]`` (MoveNet / BlazePose ``keypoints``),
- 17 ``[x, y, v]`` triples or a flat list of 51 numbers (COCO ``keypoints``).

A third number is read as COCO visibility when every one in the file is 0, 1 or 2 (0 = not
labelled: the joint is absent; 1 = labelled but occluded; 2 = visible), otherwise as a confidence.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any, ClassVar

from plugins.messages import Joint2D, Person2D, Pose2D
from workbench import Command, InputError

COCO17: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle",
)
"""COCO's keypoint order, as MoveNet, BlazePose (its first 17 in COCO mode) and COCO files use."""

DIRECT: dict[str, str] = {
    f"{side}_{part}": f"{part}_{side[0]}"
    for side in ("left", "right")
    for part in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
}

FORMATS = ("coco17",)

# One raw keypoint: x, y and the third number (visibility or confidence) when given.
RawPoint = tuple[float, float, float | None]


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` → ``(640, 480)``."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size {text!r} is not WIDTHxHEIGHT, e.g. 640x480") from None
    if width <= 0 or height <= 0:
        raise InputError(f"--size {text!r} must be positive")
    return width, height


def _person(entry: Any, where: str) -> dict[str, RawPoint]:
    """One person's COCO keypoints by name, from any of the accepted layouts."""
    if isinstance(entry, dict):
        if "keypoints" in entry:
            return _person(entry["keypoints"], where)
        named = {name: value for name, value in entry.items() if name in COCO17}
        if not named or not all(isinstance(v, dict) and "x" in v and "y" in v for v in named.values()):
            raise InputError(f"{where} is not a person's COCO keypoints {{name: {{x, y}}}}")
        return {
            name: (float(v["x"]), float(v["y"]), _third(v.get("score"))) for name, v in named.items()
        }
    if isinstance(entry, list) and entry and all(isinstance(p, dict) and "name" in p for p in entry):
        return {
            p["name"]: (float(p["x"]), float(p["y"]), _third(p.get("score")))
            for p in entry if p["name"] in COCO17
        }
    if isinstance(entry, list) and len(entry) == 3 * len(COCO17) and all(_is_number(v) for v in entry):
        entry = [entry[i : i + 3] for i in range(0, len(entry), 3)]
    if isinstance(entry, list) and len(entry) == len(COCO17) and all(isinstance(p, list) for p in entry):
        return {
            name: (float(p[0]), float(p[1]), float(p[2]) if len(p) > 2 else None)
            for name, p in zip(COCO17, entry, strict=True)
        }
    raise InputError(f"{where} is not a person's 17 COCO keypoints")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _third(value: Any) -> float | None:
    return float(value) if value is not None else None


def _people(entry: Any, where: str) -> list[dict[str, RawPoint]]:
    """A frame's people: the entry is one person, or a list of them."""
    try:
        return [_person(entry, where)]
    except InputError:
        if isinstance(entry, list):
            return [_person(person, f"{where}, person {i}") for i, person in enumerate(entry)]
        raise


def coco_to_joints(points: dict[str, RawPoint], *, visibility_flags: bool) -> dict[str, Joint2D]:
    """One person's COCO keypoints as our joints (see the module docstring for the mapping).

    >>> pts = {"left_shoulder": (10.0, 20.0, 2.0), "right_shoulder": (30.0, 20.0, 1.0), "nose": (20.0, 5.0, 2.0)}
    >>> joints = coco_to_joints(pts, visibility_flags=True)
    >>> joints["neck"].x, joints["neck"].visible, joints["head"].y
    (20.0, False, 5.0)
    """
    parts: dict[str, Joint2D] = {}
    for name, (x, y, third) in points.items():
        if visibility_flags:
            if third == 0:
                continue  # COCO v = 0: not labelled, so the joint is absent
            parts[name] = Joint2D(x=x, y=y, confidence=1.0, visible=third != 1)
        elif math.isfinite(x) and math.isfinite(y):
            parts[name] = Joint2D(x=x, y=y, confidence=1.0 if third is None else third)

    def mid(a: str, b: str) -> Joint2D | None:
        if a not in parts or b not in parts:
            return None
        p, q = parts[a], parts[b]
        return Joint2D(
            x=(p.x + q.x) / 2, y=(p.y + q.y) / 2,
            confidence=min(p.confidence, q.confidence), visible=p.visible and q.visible,
        )

    joints = {ours: parts[theirs] for theirs, ours in DIRECT.items() if theirs in parts}
    derived = {
        "neck": mid("left_shoulder", "right_shoulder"),
        "pelvis": mid("left_hip", "right_hip"),
        "head": parts.get("nose") or mid("left_ear", "right_ear"),
    }
    joints.update({name: joint for name, joint in derived.items() if joint is not None})
    return joints


def keypoints_to_poses(
    data: Any, *, size: tuple[int, int] | None = None, where: str = "keypoints"
) -> list[Pose2D]:
    """Per-frame COCO-17 keypoints (parsed JSON) as one :class:`Pose2D` per frame.

    ``size`` (width, height) scales normalised coordinates in [0, 1] to pixels.
    """
    if not isinstance(data, list):
        raise InputError(f"{where} must be a JSON list with one entry per frame")
    frames = [_people(entry, f"{where}: frame {i}") for i, entry in enumerate(data)]
    thirds = [p[2] for people in frames for person in people for p in person.values() if p[2] is not None]
    visibility_flags = bool(thirds) and all(t in (0.0, 1.0, 2.0) for t in thirds)
    sx, sy = size if size is not None else (1, 1)
    poses = []
    for i, people in enumerate(frames):
        persons = []
        for pid, person in enumerate(people):
            scaled = {name: (x * sx, y * sy, t) for name, (x, y, t) in person.items()}
            persons.append(Person2D(id=pid, joints=coco_to_joints(scaled, visibility_flags=visibility_flags)))
        poses.append(Pose2D(frame=i, people=persons))
    return poses


def import_keypoints(
    source: Path,
    out: Path,
    *,
    fmt: str = "coco17",
    normalised: bool = False,
    size: tuple[int, int] | None = None,
    topic: str = "/truth/pose2d",
    fps: float = 30.0,
) -> int:
    """Write ``source``'s keypoints to the recording ``out``; returns the number of frames."""
    from workbench.recording import Recorder

    if fmt not in FORMATS:
        raise InputError(f"unknown keypoint format {fmt!r} (known: {', '.join(FORMATS)})")
    if normalised and size is None:
        raise InputError("--normalised needs --size WxH to turn coordinates in [0, 1] into pixels")
    try:
        data = json.loads(source.read_text())
    except FileNotFoundError:
        raise InputError(f"keypoint file {source} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"keypoint file {source} is not JSON: {exc}") from None
    poses = keypoints_to_poses(data, size=size if normalised else None, where=str(source))
    out.parent.mkdir(parents=True, exist_ok=True)
    metadata = {"source": str(source), "format": fmt, "fps": str(fps)}
    recorder = Recorder(out, metadata={"workbench": {"spec_name": f"import {fmt}", **metadata}})
    try:
        for pose in poses:
            recorder.write(topic, pose, round(pose.frame * 1e9 / fps))
    finally:
        recorder.close()
    return len(poses)


class ImportCommand(Command):
    """``workbench import keypoints FILE --format coco17 --out OUT.mcap``."""

    name: ClassVar[str] = "import"
    help: ClassVar[str] = "turn another tool's output (per-frame keypoints) into a recording"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        kinds = parser.add_subparsers(dest="kind", required=True, metavar="KIND")
        keypoints = kinds.add_parser("keypoints", help="per-frame 2D keypoint JSON → Pose2D per frame")
        keypoints.add_argument("file", type=Path, metavar="FILE")
        keypoints.add_argument("--format", dest="fmt", choices=FORMATS, default="coco17")
        keypoints.add_argument("--normalised", action="store_true", help="coordinates are in [0, 1]")
        keypoints.add_argument("--size", metavar="WxH", help="frame size, for --normalised")
        keypoints.add_argument("--topic", default="/truth/pose2d")
        keypoints.add_argument("--fps", type=float, default=30.0, help="frame rate of the timestamps")
        keypoints.add_argument("--out", type=Path, required=True, metavar="OUT.mcap")

    def run(self, args: argparse.Namespace) -> int:
        count = import_keypoints(
            args.file, args.out, fmt=args.fmt, normalised=args.normalised,
            size=parse_size(args.size) if args.size else None, topic=args.topic, fps=args.fps,
        )
        print(f"wrote {count} frames of {args.topic} to {args.out}")
        return 0

