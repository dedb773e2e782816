"""Action recognition: per-frame accuracy and the confusion matrix, per truth person."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np

from plugins.messages import Action
from workbench.compare import LabelTrack, Metric, Score, Series, Stream

NO_LABEL = "(none)"


def confusion_matrix(truth: Sequence[str], predicted: Sequence[str | None]) -> tuple[list[str], list[str], np.ndarray]:
    """Counts of (truth label, predicted label) pairs; a missing prediction is ``(none)``.

    Returns ``(truth_labels, predicted_labels, counts)`` with ``counts[i, j]`` the frames whose
    truth is ``truth_labels[i]`` and prediction ``predicted_labels[j]``. The predicted labels list
    the truth labels first, in the same order, so the diagonal holds the correct frames.

    >>> rows, cols, m = confusion_matrix(["walk", "walk", "run"], ["walk", "run", None])
    >>> rows, cols, m.tolist()
    (['run', 'walk'], ['run', 'walk', '(none)'], [[0, 0, 1], [1, 1, 0]])
    """
    shown = [p if p is not None else NO_LABEL for p in predicted]
    rows = sorted(set(truth))
    cols = rows + sorted(set(shown) - set(rows) - {NO_LABEL}) + ([NO_LABEL] if NO_LABEL in shown else [])
    counts = np.zeros((len(rows), len(cols)), dtype=np.int64)
    for t, p in zip(truth, shown, strict=True):
        counts[rows.index(t), cols.index(p)] += 1
    return rows, cols, counts


def accuracy(truth: Sequence[str], predicted: Sequence[str | None]) -> float:
    """Share of frames whose predicted label equals the truth's (NaN for no frames).

    >>> accuracy(["walk", "walk", "run", "run"], ["walk", None, "run", "walk"])
    0.5
    """
    if not truth:
        return float("nan")
    return sum(t == p for t, p in zip(truth, predicted, strict=True)) / len(truth)


def pair_label(run: Action | None, truth_id: int, truth_people: int) -> str | None:
    """The run's label for a truth person: the same id, or the only person when each side has one
    (a tracker numbers people its own way)."""
    if run is None or not run.people:
        return None
    same = [p.label for p in run.people if p.id == truth_id]
    if same:
        return same[0]
    return run.people[0].label if truth_people == 1 and len(run.people) == 1 else None


class ActionAccuracy(Metric):
    """Per-frame action accuracy and confusion matrix of each truth person."""

    name: ClassVar[str] = "action"
    title: ClassVar[str] = "Actions"
    run_type: ClassVar[str] = Action.type_name
    truth_topic: ClassVar[str | None] = "/truth/action"

    def evaluate(self, run: Mapping[str, Stream], truth: Stream | None, frames: np.ndarray) -> list[Score]:
        assert truth is not None
        return [self._score(topic, stream, truth, frames) for topic, stream in run.items()]

    def _score(self, topic: str, run: Stream, truth: Stream, frames: np.ndarray) -> Score:
        truth_labels: dict[int, list[str]] = {}
        predicted: dict[int, list[str | None]] = {}
        seen_frames: dict[int, list[int]] = {}
        correct = np.full(len(frames), np.nan)
        for i, frame in enumerate(frames.tolist()):
            expected = truth.at(frame)
            if not isinstance(expected, Action) or not expected.people:
                continue
            got = run.at(frame)
            hits = []
            for person in expected.people:
                label = pair_label(got if isinstance(got, Action) else None, person.id, len(expected.people))
                truth_labels.setdefault(person.id, []).append(person.label)
                predicted.setdefault(person.id, []).append(label)
                seen_frames.setdefault(person.id, []).append(frame)
                hits.append(label == person.label)
            correct[i] = float(np.mean(hits))
        summary: dict[str, float] = {}
        all_truth = [label for pid in sorted(truth_labels) for label in truth_labels[pid]]
        all_predicted = [label for pid in sorted(truth_labels) for label in predicted[pid]]
        summary["accuracy"] = accuracy(all_truth, all_predicted)
        confusion = {}
        tracks, truth_tracks = {}, {}
        for pid in sorted(truth_labels):
            if len(truth_labels) > 1:
                summary[f"accuracy.person{pid}"] = accuracy(truth_labels[pid], predicted[pid])
            rows, cols, counts = confusion_matrix(truth_labels[pid], predicted[pid])
            confusion[str(pid)] = {"truth": rows, "predicted": cols, "counts": counts}
            person_frames = np.array(seen_frames[pid], dtype=np.int64)
            tracks[f"person {pid}"] = LabelTrack(person_frames, predicted[pid])
            truth_tracks[f"person {pid}"] = LabelTrack(person_frames, truth_labels[pid])
        return Score(
            metric=self.name,
            topic=topic,
            summary=summary,
            per_frame={"correct": Series(frames, correct, "share of people labelled right")},
            tracks=tracks,
            truth_tracks=truth_tracks,
            details={"confusion": confusion, "truth_topic": self.truth_topic},
            percent=frozenset(summary),
        )
