"""2D joint accuracy: PCK per joint, frame error rate, both against the threshold, candidate recall.

A predicted joint is correct when it lies within ``threshold`` × the truth upper-arm length
(shoulder→elbow, pixels, that frame, on the joint's own side) of the truth joint (DESIGN §2; paper
000 scores its arm joints this way and reports a ~12% frame error rate). A joint the run did not
predict is wrong. Joints without a side (head, neck, pelvis) are measured against the mean of the
two upper arms; a side whose upper arm is missing from the truth borrows the other side's.

The cores are pure functions over arrays of *rows*: one row per (frame, truth person), ``J``
joints, NaN where a joint is absent.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import ClassVar, TypeVar

import numpy as np
from scipy.optimize import linear_sum_assignment

from plugins.messages import ARM_JOINTS, JOINTS, Candidates, Pose2D
from workbench import Message
from workbench.compare import Comparison, Curve, Figure, Metric, Score, Series, Stream

M = TypeVar("M", bound=Message)

DEFAULT_THRESHOLD = 0.5
CURVE_THRESHOLDS = np.round(np.arange(0.0, 1.0001, 0.05), 2)

GROSS_THRESHOLD = 1.0
"""Upper arms: a joint farther off than this is grossly wrong. Paper 000's ~12% counts frames
with such errors only: "this does not include the cases where the estimation is roughly correct
but inaccurate"; ``gross_frame_error_rate`` is that count, beside the contract's
``frame_error_rate`` at :data:`DEFAULT_THRESHOLD`."""


def upper_arm_reference(truth: np.ndarray, joints: Sequence[str]) -> np.ndarray:
    """The length each joint is judged by: its side's truth upper arm (shoulder→elbow).

    Parameters
    ----------
    truth : (N, J, 2) truth joint positions, NaN where absent.
    joints : the J joint names, in the order of ``truth``'s second axis.

    Returns
    -------
    (N, J) lengths in pixels; NaN where neither upper arm is in the truth.

    Examples
    --------
    >>> names = ["shoulder_l", "elbow_l", "shoulder_r", "elbow_r", "head"]
    >>> t = np.array([[[0, 0], [0, 30], [50, 0], [50, 10], [25, -20]]], dtype=float)
    >>> upper_arm_reference(t, names).tolist()
    [[30.0, 30.0, 10.0, 10.0, 20.0]]
    """
    index = {name: i for i, name in enumerate(joints)}

    def arm(side: str) -> np.ndarray:
        s, e = index.get(f"shoulder_{side}"), index.get(f"elbow_{side}")
        if s is None or e is None:
            return np.full(truth.shape[0], np.nan)
        return np.asarray(np.linalg.norm(truth[:, s] - truth[:, e], axis=-1))

    left, right = arm("l"), arm("r")
    # A missing side borrows the other one, so a profile view still has a scale.
    left_or_right = np.where(np.isnan(left), right, left)
    right_or_left = np.where(np.isnan(right), left, right)
    both = np.nanmean(np.stack([left, right]), axis=0) if truth.shape[0] else left
    columns = [
        left_or_right if name.endswith("_l") else right_or_left if name.endswith("_r") else both
        for name in joints
    ]
    return np.stack(columns, axis=1) if columns else np.zeros((truth.shape[0], 0))


def normalised_errors(predicted: np.ndarray, truth: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Distance of each predicted joint to the truth, in units of its reference length.

    ``predicted`` and ``truth`` are (N, J, 2) with NaN where absent, ``reference`` (N, J).
    Returns (N, J): NaN where the joint is not evaluable (no truth joint or no reference),
    ``inf`` where the truth has the joint but the run does not (a missing joint is wrong).
    """
    distance = np.linalg.norm(predicted - truth, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        errors = distance / reference
    evaluable = ~np.isnan(truth).any(axis=-1) & np.isfinite(reference) & (reference > 0)
    missing = np.isnan(predicted).any(axis=-1)
    errors = np.where(missing, np.inf, errors)
    return np.where(evaluable, errors, np.nan)


def pck(errors: np.ndarray, threshold: float = DEFAULT_THRESHOLD) -> np.ndarray:
    """Percentage of correct keypoints per joint (share of evaluable rows within ``threshold``).

    >>> pck(np.array([[0.1, np.inf], [0.7, np.nan]])).tolist()
    [0.5, 0.0]
    """
    evaluable = ~np.isnan(errors)
    correct = (errors <= threshold) & evaluable
    counts = evaluable.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, correct.sum(axis=0) / counts, np.nan)


def wrong_rows(errors: np.ndarray, threshold: float = DEFAULT_THRESHOLD) -> np.ndarray:
    """Per row: 1.0 when any evaluable joint is wrong, 0.0 when all are right, NaN when none is
    evaluable."""
    evaluable = ~np.isnan(errors)
    wrong = ((errors > threshold) & evaluable).any(axis=1)
    return np.where(evaluable.any(axis=1), wrong.astype(float), np.nan)


def frame_error_rate(wrong: np.ndarray) -> float:
    """Share of frames with a wrong joint, over frames with any evaluable joint.

    >>> frame_error_rate(np.array([1.0, 0.0, np.nan, 0.0]))
    0.3333333333333333
    """
    known = wrong[~np.isnan(wrong)]
    return float(known.mean()) if known.size else float("nan")


def pck_curve(errors: np.ndarray, thresholds: np.ndarray = CURVE_THRESHOLDS) -> np.ndarray:
    """Mean PCK over joints as a function of the threshold (one value per threshold)."""
    known = errors[~np.isnan(errors)]
    if known.size == 0:
        return np.full(len(thresholds), np.nan)
    return np.array([(known <= t).mean() for t in thresholds])


def frame_error_curve(worst: np.ndarray, thresholds: np.ndarray = CURVE_THRESHOLDS) -> np.ndarray:
    """The frame error rate as a function of the threshold (one value per threshold), from each
    frame's worst evaluated joint (NaN: none evaluable): a frame is wrong at a threshold when
    that joint is farther off, as :func:`wrong_rows` counts it.

    >>> frame_error_curve(np.array([0.2, np.inf, np.nan, 0.7]), np.array([0.5, 1.0])).tolist()
    [0.6666666666666666, 0.3333333333333333]
    """
    known = worst[~np.isnan(worst)]
    if known.size == 0:
        return np.full(len(thresholds), np.nan)
    return np.array([(known > t).mean() for t in thresholds])


def match_people(predicted: Sequence[np.ndarray], truth: Sequence[np.ndarray]) -> list[int | None]:
    """For each truth person, the index of the predicted person paired with it (or ``None``).

    Pairs minimise the total mean distance over the joints both have (Hungarian assignment);
    people with no joint in common are never paired.
    """
    if not predicted or not truth:
        return [None] * len(truth)
    if len(predicted) == 1 and len(truth) == 1:
        return [0]  # the usual single-person clip: nothing to choose between
    cost = np.full((len(truth), len(predicted)), np.inf)
    for i, t in enumerate(truth):
        for j, p in enumerate(predicted):
            d = np.linalg.norm(p - t, axis=-1)
            if np.isfinite(d).any():
                cost[i, j] = np.nanmean(d)
    big = np.nanmax(np.where(np.isfinite(cost), cost, np.nan)) if np.isfinite(cost).any() else 0.0
    rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, 10.0 * big + 1.0))
    pairs: list[int | None] = [None] * len(truth)
    for r, c in zip(rows, cols, strict=True):
        if np.isfinite(cost[r, c]):
            pairs[r] = int(c)
    return pairs


def pose_arrays(message: Pose2D | None, joints: Sequence[str]) -> list[np.ndarray]:
    """Each person of a pose message as a (J, 2) array, NaN for the joints it lacks."""
    if message is None:
        return []
    people = []
    for person in message.people:
        array = np.full((len(joints), 2), np.nan)
        for j, name in enumerate(joints):
            joint = person.joints.get(name)
            if joint is not None:
                array[j] = (joint.x, joint.y)
        people.append(array)
    return people


def aligned_rows(
    run: Stream, truth: Stream, frames: np.ndarray, joints: Sequence[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows of (predicted, truth) per truth person of every frame the run processed.

    Returns ``(row_frames (N,), predicted (N, J, 2), truth (N, J, 2))``; a frame the run dropped,
    or a truth person nobody was matched to, has an all-NaN prediction.
    """
    row_frames: list[int] = []
    predicted_rows: list[np.ndarray] = []
    truth_rows: list[np.ndarray] = []
    empty = np.full((len(joints), 2), np.nan)
    for frame in frames.tolist():
        truth_people = pose_arrays(_as(truth.at(frame), Pose2D), joints)
        run_people = pose_arrays(_as(run.at(frame), Pose2D), joints)
        for t, p in zip(truth_people, match_people(run_people, truth_people), strict=True):
            row_frames.append(frame)
            truth_rows.append(t)
            predicted_rows.append(run_people[p] if p is not None else empty)
    shape = (0, len(joints), 2)
    return (
        np.array(row_frames, dtype=np.int64),
        np.stack(predicted_rows) if predicted_rows else np.zeros(shape),
        np.stack(truth_rows) if truth_rows else np.zeros(shape),
    )


def frame_maximum(row_frames: np.ndarray, row_values: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """The maximum of the row values of each frame (NaN for a frame without a known value)."""
    out = np.full(len(frames), np.nan)
    position = {f: i for i, f in enumerate(frames.tolist())}
    for frame, value in zip(row_frames.tolist(), row_values.tolist(), strict=True):
        i = position[frame]
        if not np.isnan(value):
            out[i] = value if np.isnan(out[i]) else max(out[i], value)
    return out


def row_mean(values: np.ndarray) -> np.ndarray:
    """The mean of the known (non-NaN) values of each row of a 2D array; NaN for an empty row."""
    known = ~np.isnan(values)
    counts = known.sum(axis=1)
    totals = np.where(known, values, 0.0).sum(axis=1)
    return np.where(counts > 0, totals / np.maximum(counts, 1), np.nan)


def _as(message: Message | None, kind: type[M]) -> M | None:
    return message if isinstance(message, kind) else None


class Pose2DAccuracy(Metric):
    """PCK per joint and the frame error rate of a run's 2D poses against ``/truth/pose2d``."""

    name: ClassVar[str] = "pose2d"
    title: ClassVar[str] = "2D joints"
    run_type: ClassVar[str] = Pose2D.type_name
    truth_topic: ClassVar[str | None] = "/truth/pose2d"

    def __init__(
        self, evaluated: Sequence[str] = ARM_JOINTS, threshold: float = DEFAULT_THRESHOLD
    ) -> None:
        self.evaluated = tuple(evaluated)
        self.threshold = threshold

    def evaluate(self, run: Mapping[str, Stream], truth: Stream | None, frames: np.ndarray) -> list[Score]:
        assert truth is not None
        return [self._score(topic, stream, truth, frames) for topic, stream in run.items()]

    def figures(self, comparison: Comparison, out_dir: Path) -> list[Figure]:
        # Imported here: the overlay module builds on this one's cores (and brings in cv2).
        from plugins.metrics.overlay import disagreement_figures

        return disagreement_figures(comparison, out_dir, self.name, self.evaluated)

    def _score(self, topic: str, run: Stream, truth: Stream, frames: np.ndarray) -> Score:
        row_frames, predicted, truth_xy = aligned_rows(run, truth, frames, JOINTS)
        errors = normalised_errors(predicted, truth_xy, upper_arm_reference(truth_xy, JOINTS))
        evaluated = [JOINTS.index(j) for j in self.evaluated]
        # PCK is listed for the evaluated joints and for every other joint the run ever predicts.
        predicted_any = ~np.isnan(predicted).any(axis=-1).all(axis=0)
        listed = evaluated + [j for j in range(len(JOINTS)) if predicted_any[j] and j not in evaluated]
        eval_errors = errors[:, evaluated]
        wrong = wrong_rows(eval_errors, self.threshold)
        per_joint = pck(errors, self.threshold)
        known = eval_errors[~np.isnan(eval_errors)]
        # Each frame's worst evaluated joint (fmax skips the NaN of joints not evaluable).
        worst = frame_maximum(row_frames, np.fmax.reduce(eval_errors, axis=1), frames)
        summary = {
            "frame_error_rate": frame_error_rate(frame_maximum(row_frames, wrong, frames)),
            "gross_frame_error_rate": float(frame_error_curve(worst, np.array([GROSS_THRESHOLD]))[0]),
            "pck": float((known <= self.threshold).mean()) if known.size else float("nan"),
            **{f"pck.{JOINTS[j]}": float(per_joint[j]) for j in listed},
            "frames": float(len(frames)),
        }
        wrong_share = row_mean(np.where(np.isnan(eval_errors), np.nan, eval_errors > self.threshold))
        mean_error = row_mean(np.where(np.isfinite(eval_errors), eval_errors, np.nan))
        return Score(
            metric=self.name,
            topic=topic,
            summary=summary,
            per_frame={
                "wrong_joints": Series(
                    frames, frame_maximum(row_frames, wrong_share, frames), "share of evaluated joints wrong"
                ),
                "error": Series(
                    frames, frame_maximum(row_frames, mean_error, frames),
                    "mean error of predicted joints (upper-arm lengths)",
                ),
            },
            curves={
                "pck_threshold": Curve(
                    CURVE_THRESHOLDS, pck_curve(eval_errors), "threshold (× upper-arm length)", "PCK"
                ),
                "frame_error_threshold": Curve(
                    CURVE_THRESHOLDS, frame_error_curve(worst),
                    "threshold (× upper-arm length)", "frame error rate",
                ),
            },
            details={
                "evaluated_joints": list(self.evaluated),
                "threshold": self.threshold,
                "truth_topic": self.truth_topic,
            },
            percent=frozenset(k for k in summary if k != "frames"),
            lower_is_better=frozenset({"frame_error_rate", "gross_frame_error_rate"}),
        )


class CandidateRecall(Metric):
    """Share of frames in which some candidate of a joint lies within the threshold of the truth."""

    name: ClassVar[str] = "candidates"
    title: ClassVar[str] = "Candidate recall"
    run_type: ClassVar[str] = Candidates.type_name
    truth_topic: ClassVar[str | None] = "/truth/pose2d"

    def __init__(self, threshold: float = DEFAULT_THRESHOLD) -> None:
        self.threshold = threshold

    def evaluate(self, run: Mapping[str, Stream], truth: Stream | None, frames: np.ndarray) -> list[Score]:
        assert truth is not None
        return [self._score(topic, stream, truth, frames) for topic, stream in run.items()]

    def _score(self, topic: str, run: Stream, truth: Stream, frames: np.ndarray) -> Score:
        names = sorted(
            {name for m in run.messages.values() if isinstance(m, Candidates) for name in m.joints}
            & set(JOINTS)
        )
        hits = np.full((len(frames), len(names)), np.nan)
        sizes: list[int] = []
        for i, frame in enumerate(frames.tolist()):
            candidates = _as(run.at(frame), Candidates)
            people = pose_arrays(_as(truth.at(frame), Pose2D), JOINTS)
            if not people:
                continue
            stacked = np.stack(people)
            reference = upper_arm_reference(stacked, JOINTS)
            for j, name in enumerate(names):
                k = JOINTS.index(name)
                evaluable = ~np.isnan(stacked[:, k]).any(axis=-1) & np.isfinite(reference[:, k])
                if not evaluable.any():
                    continue
                found = candidates.joints.get(name) if isinstance(candidates, Candidates) else None
                points = np.asarray(found.points, dtype=float).reshape(-1, 2) if found else np.zeros((0, 2))
                sizes.append(len(points))
                hits[i, j] = float(candidate_hit(points, stacked[evaluable, k], reference[evaluable, k], self.threshold))
        recall = row_mean(hits.T)
        known = hits[~np.isnan(hits)]
        summary = {
            "recall": float(known.mean()) if known.size else float("nan"),
            **{f"recall.{name}": float(r) for name, r in zip(names, recall, strict=True)},
            "candidates_per_joint": float(np.mean(sizes)) if sizes else float("nan"),
        }
        frame_recall = row_mean(hits)
        return Score(
            metric=self.name,
            topic=topic,
            summary=summary,
            per_frame={"recall": Series(frames, frame_recall, "share of joints with a candidate in reach")},
            details={"threshold": self.threshold, "truth_topic": self.truth_topic},
            percent=frozenset(k for k in summary if k.startswith("recall")),
        )


def candidate_hit(points: np.ndarray, truth: np.ndarray, reference: np.ndarray, threshold: float) -> bool:
    """Whether any candidate (K, 2) lies within ``threshold × reference`` of any truth position (P, 2).

    >>> candidate_hit(np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([[14.0, 0.0]]), np.array([10.0]), 0.5)
    True
    """
    if len(points) == 0 or len(truth) == 0:
        return False
    distance = np.linalg.norm(points[:, None, :] - truth[None, :, :], axis=-1)
    return bool((distance <= threshold * reference[None, :]).any())
