"""Report pictures for 2D poses: the frames where runs disagree most, their poses on the video frame.

The frames come from a run's recorded image channel (``/<id>/image``), or else from the video its
metadata names (``input.video``); with neither, the poses are drawn on a blank canvas. With one
run, the frames shown are those where it is most wrong.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from plugins.messages import JOINTS, Pose2D
from plugins.metrics.pose2d import pose_arrays, upper_arm_reference
from workbench.compare import Comparison, Figure, RunScores, Stream
from workbench.foxglove import CompressedImage
from workbench.recording import Recording
from workbench.report import RUN_COLOURS

BONES: tuple[tuple[str, str], ...] = (
    ("head", "neck"), ("neck", "shoulder_l"), ("neck", "shoulder_r"),
    ("shoulder_l", "elbow_l"), ("elbow_l", "wrist_l"), ("shoulder_r", "elbow_r"), ("elbow_r", "wrist_r"),
    ("neck", "pelvis"), ("pelvis", "hip_l"), ("pelvis", "hip_r"),
    ("hip_l", "knee_l"), ("knee_l", "ankle_l"), ("hip_r", "knee_r"), ("knee_r", "ankle_r"),
)
SHOWN_FRAMES = 6
MIN_GAP = 5  # frames between two shown frames, so one bad stretch does not fill the grid
THUMB_WIDTH = 420
# A joint one run has and the other lacks counts as this many upper-arm lengths apart.
MISSING_DISAGREEMENT = 1.0


def bgr(hex_colour: str) -> tuple[int, int, int]:
    """``"#1f77b4"`` → ``(180, 119, 31)``."""
    value = hex_colour.lstrip("#")
    r, g, b = (int(value[i : i + 2], 16) for i in (0, 2, 4))
    return b, g, r


def pose_disagreement(a: np.ndarray, b: np.ndarray, reference: np.ndarray) -> float:
    """How far apart two predictions (J, 2) are, in reference lengths (J,), averaged over joints.

    A joint in one and not the other counts as :data:`MISSING_DISAGREEMENT`; a joint in neither
    or without a reference does not count.

    >>> a = np.array([[0.0, 0.0], [10.0, 0.0], [np.nan, np.nan]])
    >>> b = np.array([[0.0, 5.0], [np.nan, np.nan], [np.nan, np.nan]])
    >>> pose_disagreement(a, b, np.array([10.0, 10.0, 10.0]))
    0.75
    """
    has_a, has_b = ~np.isnan(a).any(axis=1), ~np.isnan(b).any(axis=1)
    counted = (has_a | has_b) & np.isfinite(reference) & (reference > 0)
    if not counted.any():
        return 0.0
    both = has_a & has_b & counted
    values = np.where(has_a ^ has_b, MISSING_DISAGREEMENT, 0.0)
    values[both] = np.linalg.norm(a[both] - b[both], axis=1) / reference[both]
    return float(values[counted].mean())


def pick_frames(frames: np.ndarray, badness: np.ndarray, count: int = SHOWN_FRAMES, gap: int = MIN_GAP) -> list[int]:
    """The ``count`` worst frames, at least ``gap`` apart, in frame order (NaN and 0 never picked).

    >>> pick_frames(np.arange(10), np.array([0, 5, 4, 0, 0, 0, 0, 0, 3, 0.0]), count=3, gap=3)
    [1, 8]
    """
    chosen: list[int] = []
    for i in np.argsort(-np.nan_to_num(badness, nan=0.0), kind="stable"):
        if len(chosen) == count or not badness[i] > 0:
            break
        if all(abs(int(frames[i]) - c) >= gap for c in chosen):
            chosen.append(int(frames[i]))
    return sorted(chosen)


def _first_person(stream: Stream | None, frame: int) -> np.ndarray:
    message = stream.at(frame) if stream is not None else None
    people = pose_arrays(message if isinstance(message, Pose2D) else None, JOINTS)
    return people[0] if people else np.full((len(JOINTS), 2), np.nan)


def disagreement_curve(
    runs: Sequence[RunScores], topic: str, truth: Stream | None, frames: np.ndarray, evaluated: Sequence[str]
) -> np.ndarray:
    """Per frame, the largest :func:`pose_disagreement` of any two runs over the evaluated joints."""
    columns = [JOINTS.index(j) for j in evaluated]
    out = np.zeros(len(frames))
    for n, frame in enumerate(frames.tolist()):
        poses = [_first_person(run.streams.get(topic), frame)[columns] for run in runs]
        scale_from = _first_person(truth, frame) if truth is not None else _first_person(runs[0].streams.get(topic), frame)
        reference = upper_arm_reference(scale_from[None], JOINTS)[0][columns]
        out[n] = max(
            (pose_disagreement(poses[i], poses[j], reference) for i in range(len(poses)) for j in range(i + 1, len(poses))),
            default=0.0,
        )
    return out


def frame_images(run: RunScores, wanted: set[int]) -> dict[int, np.ndarray]:
    """The video frames ``wanted`` of a run, from its image channel or else its input video."""
    if not wanted:
        return {}
    with Recording(run.path) as recording:
        image_topics = [
            t for t, schema in recording.topics().items()
            if schema == CompressedImage.type_name and t.endswith("/image")
        ]
        if image_topics:
            found = {}
            for _, _, message in recording.messages(topics=image_topics[:1]):
                if message.frame in wanted and isinstance(message, CompressedImage):
                    image = cv2.imdecode(np.frombuffer(message.data, np.uint8), cv2.IMREAD_COLOR)
                    if image is not None:
                        found[message.frame] = image
            return found
    video = run.metadata.get("input.video")
    if not video or not Path(video).is_file():
        return {}
    capture = cv2.VideoCapture(video)
    found = {}
    try:
        for frame in sorted(wanted):
            capture.set(cv2.CAP_PROP_POS_FRAMES, frame)
            ok, image = capture.read()
            if ok:
                found[frame] = image
    finally:
        capture.release()
    return found


def draw_pose(image: np.ndarray, joints: np.ndarray, colour: tuple[int, int, int], *, truth: bool = False) -> None:
    """Draw a (J, 2) pose (NaN = absent) on ``image`` in place; the truth as a white outline."""
    scale = max(1.0, image.shape[1] / 640)
    thickness = max(1, round(2 * scale))
    index = {name: i for i, name in enumerate(JOINTS)}
    for a, b in BONES:
        p, q = joints[index[a]], joints[index[b]]
        if np.isnan(p).any() or np.isnan(q).any():
            continue
        p1, q1 = tuple(np.rint(p).astype(int)), tuple(np.rint(q).astype(int))
        if truth:
            cv2.line(image, p1, q1, (0, 0, 0), thickness + 2, cv2.LINE_AA)
            cv2.line(image, p1, q1, (255, 255, 255), thickness, cv2.LINE_AA)
        else:
            cv2.line(image, p1, q1, colour, thickness + 1, cv2.LINE_AA)
    for point in joints:
        if np.isnan(point).any():
            continue
        centre = tuple(np.rint(point).astype(int))
        radius = max(3, round(4 * scale))
        if truth:
            cv2.circle(image, centre, radius, (255, 255, 255), thickness, cv2.LINE_AA)
        else:
            cv2.circle(image, centre, radius, colour, -1, cv2.LINE_AA)
            cv2.circle(image, centre, radius, (0, 0, 0), 1, cv2.LINE_AA)


def crop_to(image: np.ndarray, poses: Sequence[np.ndarray], margin: float = 0.35) -> np.ndarray:
    """The part of ``image`` around the poses (with a margin), scaled to the thumbnail width."""
    points = np.concatenate([p[~np.isnan(p).any(axis=1)] for p in poses] or [np.zeros((0, 2))])
    h, w = image.shape[:2]
    if len(points):
        lo, hi = points.min(axis=0), points.max(axis=0)
        side = max(hi - lo) * (1 + 2 * margin) + 40
        centre = (lo + hi) / 2
        x0, y0 = (int(max(0, c - side / 2)) for c in centre)
        x1, y1 = int(min(w, centre[0] + side / 2)), int(min(h, centre[1] + side / 2))
        if x1 - x0 > 8 and y1 - y0 > 8:
            image = image[y0:y1, x0:x1]
    scale = THUMB_WIDTH / image.shape[1]
    return cv2.resize(image, (THUMB_WIDTH, max(1, round(image.shape[0] * scale))), interpolation=cv2.INTER_AREA)


def canvas_for(poses: Sequence[np.ndarray]) -> np.ndarray:
    """A grey canvas large enough for the poses, when no video frame was recorded."""
    points = np.concatenate([p[~np.isnan(p).any(axis=1)] for p in poses] or [np.zeros((0, 2))])
    extent = (points.max(axis=0) + 40).astype(int) if len(points) else np.array([320, 240])
    return np.full((max(extent[1], 64), max(extent[0], 64), 3), 60, np.uint8)


def disagreement_figures(
    comparison: Comparison, out_dir: Path, metric: str, evaluated: Sequence[str]
) -> list[Figure]:
    """Per 2D pose topic: the frames where the runs disagree most (or one run is most wrong),
    with the truth and every run's pose drawn on the frame."""
    figures = []
    topics = list(dict.fromkeys(s.topic for run in comparison.runs for s in run.scores if s.metric == metric))
    for topic in topics:
        runs = [run for run in comparison.runs if topic in run.streams]
        if not runs:
            continue
        truth = next((r.truth_streams.get("/truth/pose2d") for r in runs if "/truth/pose2d" in r.truth_streams), None)
        frames = runs[0].frames
        if len(runs) > 1:
            badness = disagreement_curve(runs, topic, truth, frames, evaluated)
            why = "runs disagree by {:.2f} upper-arm lengths"
        else:
            score = runs[0].score(metric, topic)
            series = score.per_frame.get("wrong_joints") if score else None
            badness = series.values if series is not None else np.zeros(len(frames))
            why = "{:.0%} of the evaluated joints wrong"
        chosen = pick_frames(frames, badness)
        images = frame_images(runs[0], set(chosen))
        position = {f: i for i, f in enumerate(frames.tolist())}
        for frame in chosen:
            poses = [_first_person(run.streams.get(topic), frame) for run in runs]
            truth_pose = _first_person(truth, frame) if truth is not None else None
            drawn = [*poses, *([truth_pose] if truth_pose is not None else [])]
            image = images.get(frame)
            image = image.copy() if image is not None else canvas_for(drawn)
            for run, pose in zip(runs, poses, strict=True):
                draw_pose(image, pose, bgr(RUN_COLOURS[comparison.runs.index(run) % len(RUN_COLOURS)]))
            # The truth goes on top, thin, so it stays visible where a run lies on it.
            if truth_pose is not None:
                draw_pose(image, truth_pose, (255, 255, 255), truth=True)
            name = f"overlay-{topic.strip('/').replace('/', '-')}-{frame:06d}.png"
            cv2.imwrite(str(out_dir / name), crop_to(image, drawn))
            figures.append(Figure(f"frame {frame}", name, why.format(badness[position[frame]])))
    return figures
