"""Tracking by detection: stable hypothesis ids for the people of successive frames.

Paper 001's image module extends a people detector "with a tracking-by-detection approach to get
consistent tracks over time". Each frame's person boxes are matched to the tracks' predicted boxes
by the Hungarian algorithm on an IoU plus centroid-distance cost, gated so that far pairs never
match; tracks move with a constant-velocity model, are born after ``min_hits`` consecutive
matches and die after ``max_misses`` frames without one (the scheme of SORT, Bewley et al. 2016,
without its Kalman filter).

Silhouettes drop out for many frames at a time (a person who pauses fades into the background
model, a passer-by hides them), so a confirmed track outlives its misses by far more than SORT's
few frames: while lost it stops moving after ``coast`` frames of extrapolation (a blob's velocity
is too noisy to trust further) and its gate widens by ``reach`` box heights per frame, about a
walker's speed, so that the person found again near where they were lost takes their old id back
(re-identification by position, the lost-track recovery of DeepSORT's matching cascade, Wojke et
al. 2017, without the appearance term).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.optimize import linear_sum_assignment

from plugins.messages import BodyPartHints, PersonHints
from workbench import Input, Kind, Node, Output


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over union of every pair of boxes.

    Parameters
    ----------
    a : ndarray, shape (N, 4)
    b : ndarray, shape (M, 4)
        Boxes as ``(x, y, w, h)``.

    Returns
    -------
    ndarray, shape (N, M)

    Examples
    --------
    >>> box_iou(np.array([[0, 0, 2, 2]]), np.array([[1, 0, 2, 2], [5, 5, 1, 1]])).round(3).tolist()
    [[0.333, 0.0]]
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    left = np.maximum(a[:, None, 0], b[None, :, 0])
    top = np.maximum(a[:, None, 1], b[None, :, 1])
    right = np.minimum(a[:, None, 0] + a[:, None, 2], b[None, :, 0] + b[None, :, 2])
    bottom = np.minimum(a[:, None, 1] + a[:, None, 3], b[None, :, 1] + b[None, :, 3])
    inter = np.clip(right - left, 0, None) * np.clip(bottom - top, 0, None)
    union = (a[:, 2] * a[:, 3])[:, None] + (b[:, 2] * b[:, 3])[None, :] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def association_cost(
    predicted: np.ndarray,
    detected: np.ndarray,
    max_distance: float | np.ndarray,
    max_scale: float = np.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """Cost of explaining each detection by each track, and which pairs pass the gate.

    ``cost = (1 - IoU) + d / h`` where ``d`` is the distance between the box centres and ``h`` the
    mean height of the two boxes, so the cost is scale-free; a pair is feasible when
    ``d / h <= max_distance`` and the heights differ by at most a factor ``max_scale``. The
    distance term keeps small, fast people (whose boxes no longer overlap from frame to frame)
    matchable where IoU alone is zero; the scale gate keeps a track from jumping between a whole
    silhouette and a fragment of it (a head, a pair of legs) or a group it merged into, which
    moves its box by half a body in one frame.

    Parameters
    ----------
    predicted : ndarray, shape (N, 4)
        Tracks' predicted boxes ``(x, y, w, h)``.
    detected : ndarray, shape (M, 4)
    max_distance : float or ndarray, shape (N,)
        Gate on the centre distance, in box heights; one per track or one for all.
    max_scale : float
        Gate on the ratio of the boxes' heights (≥ 1).

    Returns
    -------
    cost : ndarray, shape (N, M)
    feasible : ndarray of bool, shape (N, M)
    """
    predicted = np.asarray(predicted, dtype=np.float64).reshape(-1, 4)
    detected = np.asarray(detected, dtype=np.float64).reshape(-1, 4)
    centre_p = predicted[:, :2] + predicted[:, 2:] / 2
    centre_d = detected[:, :2] + detected[:, 2:] / 2
    distance = np.linalg.norm(centre_p[:, None, :] - centre_d[None, :, :], axis=2)
    height = np.maximum((predicted[:, None, 3] + detected[None, :, 3]) / 2, 1e-9)
    relative = distance / height
    scale = np.abs(np.log(np.maximum(predicted[:, None, 3], 1e-9) / np.maximum(detected[None, :, 3], 1e-9)))
    gate = np.broadcast_to(np.asarray(max_distance, dtype=np.float64), (len(predicted),))
    feasible = (relative <= gate[:, None]) & (scale <= np.log(max_scale))
    return (1.0 - box_iou(predicted, detected)) + relative, feasible


def assign(cost: np.ndarray, feasible: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-cost one-to-one matching of rows (tracks) to columns (detections) within the gate.

    Infeasible pairs are priced above any feasible matching, solved by the Hungarian algorithm
    (``scipy.optimize.linear_sum_assignment``), and dropped from the result, so a row or column
    left without a feasible partner stays unmatched rather than taking a far one.

    Returns
    -------
    matches : ndarray of int, shape (K, 2)
        ``(row, column)`` pairs.
    unmatched_rows, unmatched_columns : ndarray of int
    """
    n_rows, n_cols = cost.shape
    if n_rows == 0 or n_cols == 0:
        return np.zeros((0, 2), dtype=np.int64), np.arange(n_rows), np.arange(n_cols)
    forbidden = 1.0 + n_rows * n_cols * (np.abs(cost[feasible]).max(initial=0.0) + 1.0)
    rows, cols = linear_sum_assignment(np.where(feasible, cost, forbidden))
    keep = feasible[rows, cols]
    matches = np.stack([rows[keep], cols[keep]], axis=1).astype(np.int64)
    return (
        matches,
        np.setdiff1d(np.arange(n_rows), matches[:, 0]),
        np.setdiff1d(np.arange(n_cols), matches[:, 1]),
    )


@dataclass
class Track:
    box: np.ndarray  # x, y, w, h of the last match
    velocity: np.ndarray  # centre displacement per frame
    hits: int = 1
    misses: int = 0
    id: int | None = None  # given when the track is confirmed

    def predicted(self, coast: int) -> np.ndarray:
        """The box moved on by the velocity for this frame, for at most ``coast`` frames."""
        shift = self.velocity * min(self.misses + 1, coast)
        return np.concatenate([self.box[:2] + shift, self.box[2:]])


class BoxTracker:
    """Constant-velocity multi-person tracker over boxes; :meth:`update` once per frame.

    Parameters
    ----------
    min_hits : int
        Consecutive matches before a track is confirmed and given an id (birth).
    max_misses : int
        Frames a confirmed track survives without a match (death after that).
    max_distance : float
        Association gate, in box heights (see :func:`association_cost`), for a track matched in
        the previous frame.
    velocity_smoothing : float
        Weight of the newest displacement in the exponentially smoothed velocity.
    max_scale : float
        Association gate on the ratio of box heights (see :func:`association_cost`).
    reach : float
        Widening of the gate per missed frame, in box heights.
    coast : int
        Frames a missed track's box is moved on by its velocity; after that it waits in place.
    """

    def __init__(
        self,
        min_hits: int = 3,
        max_misses: int = 10,
        max_distance: float = 1.0,
        velocity_smoothing: float = 0.5,
        max_scale: float = np.inf,
        reach: float = 0.02,
        coast: int = 5,
    ) -> None:
        self.min_hits, self.max_misses, self.max_scale = min_hits, max_misses, max_scale
        self.reach, self.coast = reach, coast
        self.max_distance, self.velocity_smoothing = max_distance, velocity_smoothing
        self.tracks: list[Track] = []
        self.next_id = 0

    def update(self, boxes: np.ndarray) -> np.ndarray:
        """Match this frame's boxes (M×4) to the tracks; returns each box's track id, or -1."""
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        predicted = np.array([track.predicted(self.coast) for track in self.tracks]).reshape(-1, 4)
        gate = self.max_distance + self.reach * np.array([track.misses for track in self.tracks])
        cost, feasible = association_cost(predicted, boxes, gate, self.max_scale)
        # Confirmed tracks choose first (the cascade of DeepSORT): a tentative track, often born
        # of a fragment, must not take a body from the track that has followed it for seconds.
        confirmed = np.array([track.id is not None for track in self.tracks], dtype=bool)
        matches, new = [], np.arange(len(boxes))
        for stage in (np.flatnonzero(confirmed), np.flatnonzero(~confirmed)):
            pairs, _, _ = assign(cost[np.ix_(stage, new)], feasible[np.ix_(stage, new)])
            matches += [(stage[row], new[col]) for row, col in pairs]
            new = np.delete(new, pairs[:, 1])
        matched = {row for row, _ in matches}
        lost = [row for row in range(len(self.tracks)) if row not in matched]
        ids = np.full(len(boxes), -1, dtype=np.int64)
        for row, col in matches:
            track = self.tracks[row]
            step = (boxes[col, :2] + boxes[col, 2:] / 2 - track.box[:2] - track.box[2:] / 2) / (
                track.misses + 1
            )
            track.velocity = (
                self.velocity_smoothing * step + (1 - self.velocity_smoothing) * track.velocity
                if track.hits > 1
                else step
            )
            track.box, track.hits, track.misses = boxes[col], track.hits + 1, 0
            if track.id is None and track.hits >= self.min_hits:
                track.id, self.next_id = self.next_id, self.next_id + 1
            if track.id is not None:
                ids[col] = track.id
        for row in lost:
            self.tracks[row].misses += 1
        # A tentative track dies at its first miss; a confirmed one coasts for max_misses frames.
        self.tracks = [
            track
            for track in self.tracks
            if track.misses == 0 or (track.id is not None and track.misses <= self.max_misses)
        ]
        for col in new:
            self.tracks.append(Track(box=boxes[col], velocity=np.zeros(2)))
            if self.min_hits <= 1:
                self.tracks[-1].id, self.next_id = self.next_id, self.next_id + 1
                ids[col] = self.tracks[-1].id
        return ids


def person_box(person: PersonHints) -> np.ndarray:
    """The person's box, or the extent of its parts when the detector gave none."""
    if person.box is not None:
        return np.asarray(person.box, dtype=np.float64)
    xy = np.array([(part.x, part.y) for part in person.parts])
    low, high = xy.min(axis=0), xy.max(axis=0)
    return np.concatenate([low, np.maximum(high - low, 1.0)])


class TrackHints(Node):
    """Gives each person of the input a stable hypothesis id by tracking their boxes."""

    name = "hints.track"
    kind = Kind.STREAM
    inputs = {
        "hints": Input(BodyPartHints, doc="per-frame people, ids arbitrary (e.g. blob index)")
    }
    outputs = {"hints": Output(BodyPartHints, doc="confirmed tracks only, id = hypothesis id")}
    doc = "Tracking by detection: Hungarian matching on IoU + centre distance, constant velocity."

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        # Defaults measured on the real pedestrian clip, whose silhouettes split and merge: a
        # track that may jump a full box height (the old gate) or between a body and its fragment
        # moved its box at 1.9 box heights/s median, a run; these gates give 0.6, a walk.
        # A silhouette lost for up to 2 s at 50 fps (a pause into the background, an occlusion)
        # takes its id back when found within a walker's reach: on the real clip's 150 frames
        # 76 ids become 42 (34 with the silhouette's stacked-blob join), 1014 tracked person-frames
        # 1317 (notes/paper001_real_video.md).
        min_hits: int = Field(5, ge=1, description="Consecutive matches before a track gets an id.")
        max_misses: int = Field(
            100, ge=0, description="Frames a track survives unmatched before it dies."
        )
        max_distance: float = Field(
            0.5, gt=0, description="Gate: centre distance at most this many box heights."
        )
        velocity_smoothing: float = Field(0.2, gt=0, le=1)
        max_scale: float = Field(
            1.5, ge=1, description="Gate: box heights differ by at most this factor."
        )
        reach: float = Field(
            0.02,
            ge=0,
            description="Gate widening per missed frame, in box heights (0.02: a walk at 50 fps).",
        )
        coast: int = Field(5, ge=1, description="Missed frames a track moves on by its velocity.")

    def __init__(self, params, context):  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        self.tracker = BoxTracker(
            params.min_hits, params.max_misses, params.max_distance, params.velocity_smoothing,
            params.max_scale, params.reach, params.coast,
        )

    def process(self, frame: int, hints: BodyPartHints) -> dict[str, BodyPartHints]:
        people = [person for person in hints.people if person.parts or person.box is not None]
        boxes = np.array([person_box(person) for person in people]).reshape(-1, 4)
        ids = self.tracker.update(boxes)
        tracked = [
            person.model_copy(update={"id": int(track_id)})
            for person, track_id in zip(people, ids, strict=True)
            if track_id >= 0
        ]
        return {"hints": BodyPartHints(people=sorted(tracked, key=lambda person: person.id))}
