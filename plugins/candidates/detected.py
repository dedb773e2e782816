"""Detected candidates (Gao & Shi, paper 000, §4.1.2, Fig. 6): the states of the arm-joint nodes.

- Shoulders: the girdle assumed from the face (:mod:`plugins.candidates.girdle`), first, then its
  leaned, bent and turned hypotheses, which the post-inference refinement chooses among.
- Elbows: "we accumulate motion cues in rectangles with width approximate the width of upper arm,
  rotating around assumed shoulder joints. For each rectangle at a rotation angle, we ... find the
  major connected component of motion cues. The border of the connected component at far end from
  the shoulder joint is detected as a candidate elbow joint position." Rectangles rotate about
  every shoulder hypothesis, and every component, not only the major one, gives its far border
  (:func:`far_borders`).
- Wrists: "detected based on the color model obtained from face detection": the skin blobs outside
  the face within an arm's reach of the shoulder; and, the same structure one joint further, the
  far borders of motion in forearm rectangles rotating about every elbow candidate, for hands in
  shade or too small to be skin blobs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.candidates.girdle import Girdle, face_girdle, girdle_hypotheses
from plugins.messages import Candidates, JointCandidates, Mask, ViewLabel
from plugins.messages.candidates import HAND_SCORE
from plugins.messages.features import Faces, SkinBlob, SkinBlobs
from workbench import Input, Kind, Node, Output

SIDES = ("l", "r")
CANDIDATE_JOINTS = ("shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r")
SAMPLES_ACROSS = 5
"""Samples across a :func:`far_borders` rectangle's width."""


def joint_candidates(points: np.ndarray, scores: np.ndarray) -> JointCandidates:
    return JointCandidates(
        points=np.asarray(points, np.float32).reshape(-1, 2), scores=np.asarray(scores, np.float32).reshape(-1)
    )


def rectangle_offsets(angles: np.ndarray, length: float, width: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample offsets of rectangles rotated about the origin, ``step`` px apart along and across.

    Rectangle a points along ``angles[a]`` (radians, image axes) from the origin for ``length`` px
    and is ``width`` px wide; its samples are ``r`` along the axis (``0, step, …`` < ``length``)
    and ``u`` across it (centred). Returns ``(dx, dy, u)``: dx, dy of shape A × R × U, u of shape U.
    """
    r = np.arange(0.0, max(length, 1.0), step, dtype=np.float32)[None, :, None]
    across = max(1, int(round(width / step)))
    u = ((np.arange(across, dtype=np.float32) - (across - 1) / 2) * step)[None, None, :]
    c = np.cos(angles).astype(np.float32)[:, None, None]
    s = np.sin(angles).astype(np.float32)[:, None, None]
    return (r * c - u * s), (r * s + u * c), u[0, 0]


def far_borders(
    energy: np.ndarray,
    pivots: np.ndarray,
    length: float,
    width: float,
    n_angles: int = 36,
    min_fill: float = 0.04,
    samples_across: int = SAMPLES_ACROSS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Far borders of motion in rectangles rotated about pivots (Gao & Shi, §4.1.2, Fig. 6(a)).

    For each pivot and each of ``n_angles`` rectangles of ``length × width`` px rotated about it,
    the motion pixels inside are clustered into runs of consecutive occupied rows (a row across a
    rectangle as narrow as the arm holds one limb, so a run is the connected component along the
    axis); the border of each run at the far end from the pivot — its last row, at its mean
    lateral offset — is a candidate, scored by the share of the rectangle the run fills. The paper
    keeps only the major component; every run filling at least ``min_fill`` is kept here, because
    when the whole body moves the major one is often the torso beside the shoulder and the arm is
    a smaller run beyond it.

    Every rectangle of every pivot is sampled ``samples_across`` times across its width, rows as
    far apart, with one :func:`cv2.remap`: the cost does not grow with the image's resolution.

    Parameters
    ----------
    energy : ndarray
        H×W motion-energy image E_τ (non-zero = motion).
    pivots : ndarray
        P×2 (x, y) centres of rotation: assumed shoulders for elbows, elbow candidates for wrists.
    length, width : float
        Rectangle size: a little longer than the limb, about as wide.
    n_angles : int
        Rotation angles, evenly spaced over the full circle.
    min_fill : float
        Least share of the rectangle a run must fill to give a candidate.
    samples_across : int
        Samples across the rectangle's width.

    Returns
    -------
    points : ndarray
        K×2 float32 (x, y).
    scores : ndarray
        K float32 in (0, 1].
    pivot : ndarray
        K int, the index of each candidate's pivot.
    """
    return _far_borders(motion_mask(energy), pivots, rectangles(length, width, n_angles, samples_across), min_fill)


def motion_mask(energy: np.ndarray) -> np.ndarray:
    """The motion pixels of ``energy`` as float32 0/1, the image :func:`far_borders` samples:
    remapped as float32, the samples need no conversion to be summed."""
    return (np.asarray(energy) > 0).astype(np.float32)


@dataclass(frozen=True)
class Rectangles:
    """The sample offsets of :func:`far_borders`' rotated rectangles, made once a frame for all
    pivots: ``dx, dy`` A × R × U, ``u`` the U lateral offsets, rows ``step`` px apart, and the
    angles' cosines and sines."""

    cos: np.ndarray
    sin: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    u: np.ndarray
    step: float


def rectangles(length: float, width: float, n_angles: int, samples_across: int = SAMPLES_ACROSS) -> Rectangles:
    """The :class:`Rectangles` of :func:`far_borders` with these parameters."""
    angles = np.linspace(0.0, 2 * np.pi, n_angles, endpoint=False)
    step = max(1.0, width / samples_across)
    dx, dy, u = rectangle_offsets(angles, length, width, step)
    return Rectangles(np.cos(angles), np.sin(angles), dx, dy, u, step)


def _far_borders(
    moving: np.ndarray, pivots: np.ndarray, shapes: Rectangles, min_fill: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`far_borders` on the :func:`motion_mask` ``moving`` and the rectangles ``shapes``."""
    pivots = np.asarray(pivots, np.float32).reshape(-1, 2)
    empty = np.zeros((0, 2), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int64)
    if len(pivots) == 0:
        return empty
    n_angles, n_rows, n_across = shapes.dx.shape
    map_x = (pivots[:, 0, None, None, None] + shapes.dx[None]).reshape(len(pivots) * n_angles, -1)
    map_y = (pivots[:, 1, None, None, None] + shapes.dy[None]).reshape(len(pivots) * n_angles, -1)
    sampled = cv2.remap(
        moving, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0
    ).reshape(-1, n_across)
    per_row = (sampled @ np.ones(n_across, np.float32)).reshape(-1, n_rows)
    lateral_row = (sampled @ shapes.u).reshape(-1, n_rows)
    # Runs of occupied rows: with a still row padded at both ends, occupancy steps up at a run's
    # first row and down after its last, alternately, and np.nonzero lists the steps in
    # (rectangle, row) order, so they pair up start, end, start, end, …
    padded = np.zeros((len(per_row), n_rows + 2), np.int8)
    padded[:, 1:-1] = per_row > 0
    rect, row = np.nonzero(np.diff(padded, axis=1))
    rect, start, end = rect[0::2], row[0::2], row[1::2] - 1
    pixels, lateral_sum = np.cumsum(per_row, axis=1), np.cumsum(lateral_row, axis=1)
    area = pixels[rect, end] - pixels[rect, start] + per_row[rect, start]
    fill = area / float(n_rows * n_across)
    keep = fill >= min_fill
    if not keep.any():
        return empty
    rect, start, end, area, fill = rect[keep], start[keep], end[keep], area[keep], fill[keep]
    far = end.astype(np.float32) * np.float32(shapes.step)
    lateral = (lateral_sum[rect, end] - lateral_sum[rect, start] + lateral_row[rect, start]) / area
    cos, sin = shapes.cos[rect % n_angles], shapes.sin[rect % n_angles]
    origin = pivots[rect // n_angles]
    points = np.stack(
        [origin[:, 0] + far * cos - lateral * sin, origin[:, 1] + far * sin + lateral * cos], axis=1
    ).astype(np.float32)
    return points, fill.astype(np.float32), (rect // n_angles).astype(np.int64)


def _of_pivots(
    found: tuple[np.ndarray, np.ndarray, np.ndarray], first: int, count: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The candidates of :func:`far_borders` about pivots ``first … first + count − 1``, their
    pivot indices counted from ``first``."""
    points, scores, pivot = found
    mine = (pivot >= first) & (pivot < first + count)
    return points[mine], scores[mine], pivot[mine] - first


def suppress_near(
    points: np.ndarray, scores: np.ndarray, radius: float, limit: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Greedy non-maximum suppression: drop candidates within ``radius`` of a better one, then
    keep at most ``limit`` of the best (the inference costs K² per limb)."""
    if len(points) == 0:
        return points, scores
    order = np.argsort(-scores, kind="stable")
    points, scores = points[order], scores[order]
    # Only the best candidate of each cell of side radius/√2 competes (two in one cell are within
    # the radius; greedy suppression is approximated). The greedy pass then takes the next
    # ``block`` survivors' distances to all at once and walks them in order, so its numpy calls
    # number about one per kept candidate (at most ``limit``), not one per test, and it never
    # forms the K × K distances.
    cell = np.floor(points / max(radius / np.sqrt(2.0), 1e-6)).astype(np.int64)
    _, first = np.unique(cell[:, 0] * 1_000_003 + cell[:, 1], return_index=True)
    left = np.sort(first)
    x, y = points[left, 0], points[left, 1]
    alive = np.ones(len(left), bool)
    kept: list[int] = []
    radius2 = radius * radius
    block = 32 if limit is None else limit
    while alive.any() and (limit is None or len(kept) < limit):
        tried = np.flatnonzero(alive)[:block]
        dx, dy = x[None, :] - x[tried, None], y[None, :] - y[tried, None]
        far = dx * dx + dy * dy >= radius2
        for row, index in enumerate(tried.tolist()):
            if not alive[index]:
                continue
            kept.append(index)
            alive &= far[row]
            alive[index] = False
            if len(kept) == limit:
                break
    chosen = left[kept]
    return points[chosen], scores[chosen]


def wrist_candidates(
    blobs: list[SkinBlob], shoulder: np.ndarray, reach: float, min_elongation: float = 1.5
) -> tuple[np.ndarray, np.ndarray]:
    """Wrist/hand candidates from skin blobs within ``reach`` px of a shoulder (Gao & Shi, §4.1.2).

    Each blob gives its centroid (a hand); an elongated blob (principal half-length over
    ``min_elongation`` × the radius of a disc of its area) is a bare forearm with its hand, and
    also gives both ends of its axis. Scored by the blob's mean skin likelihood.
    """
    points, scores = [], []
    for blob in blobs:
        (x0, y0), (x1, y1) = blob.ends
        half_length = 0.5 * np.hypot(x1 - x0, y1 - y0)
        disc_radius = np.sqrt(blob.area / np.pi)
        options = [(blob.x, blob.y)]
        if half_length > min_elongation * disc_radius:
            options += [(x0, y0), (x1, y1)]
        points += options
        scores += [blob.score] * len(options)
    if not points:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    points_array, scores_array = np.asarray(points, np.float32), np.asarray(scores, np.float32)
    near = np.linalg.norm(points_array - shoulder, axis=1) <= reach
    return points_array[near], scores_array[near]


def detected_candidates(
    girdle: Girdle,
    head: np.ndarray,
    energy: np.ndarray,
    blobs: list[SkinBlob],
    *,
    n_angles: int = 36,
    length_of_upper_arm: float = 1.15,
    width_of_arm: float = 1.0,
    min_fill: float = 0.04,
    reach_of_upper_arm: float = 2.6,
    rest_candidate: bool = True,
    hypotheses: bool = True,
    suppress_of_upper_arm: float = 0.3,
    max_elbows: int = 32,
    max_wrists: int = 32,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """All detected candidates of one frame, per joint name, as ``(points K×2, scores K)``.

    The paper's structure, joint by joint along the arm (§4.1.2):

    - shoulders: the girdle assumed from the head at ``head`` and, with ``hypotheses``, the
      hypotheses of :func:`~plugins.candidates.girdle.girdle_hypotheses` (the assumed girdle first);
    - elbows: far borders of motion in upper-arm rectangles rotated about every shoulder
      hypothesis (:func:`far_borders`), scored by fill × the hypothesis' prior; ``rest_candidate``
      adds the hanging arm (straight below the assumed shoulder, score 0), so a still arm — no
      motion, hence no motion candidate — keeps a state;
    - wrists: skin blobs within reach (:func:`wrist_candidates`) — a hand in shade or behind the
      body is no skin blob, so also the far borders of motion in forearm rectangles rotated about
      every elbow candidate.

    Near-duplicates (within ``suppress_of_upper_arm`` upper arms of a better candidate) are
    suppressed and at most ``max_elbows`` / ``max_wrists`` kept, skin wrists first.
    """
    girdles, priors = girdle_hypotheses(girdle, head) if hypotheses else ([girdle], np.ones(1))
    length, width = length_of_upper_arm * girdle.upper_arm, width_of_arm * girdle.arm_width
    radius = suppress_of_upper_arm * girdle.upper_arm
    moving, shapes = motion_mask(energy), rectangles(length, width, n_angles)
    # Both arms' rectangles go through one far_borders call per joint, the per-call cost being
    # most of it at this size; its candidates come pivot by pivot, so each side's are its pivots'.
    shoulders = {side: np.stack([g.shoulder(side) for g in girdles]).astype(np.float32) for side in SIDES}
    found = _far_borders(moving, np.vstack(list(shoulders.values())), shapes, min_fill)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    elbows: dict[str, np.ndarray] = {}
    for first, side in zip((0, len(girdles)), SIDES, strict=True):
        out[f"shoulder_{side}"] = suppress_near(shoulders[side], priors.astype(np.float32), radius)
        points, scores, pivot = _of_pivots(found, first, len(girdles))
        chosen, chosen_scores = suppress_near(points, scores * priors[pivot].astype(np.float32), radius, max_elbows)
        if rest_candidate:
            rest = girdle.shoulder(side) + np.array([0.0, girdle.upper_arm])
            chosen = np.vstack([chosen, rest[None]]).astype(np.float32)
            chosen_scores = np.append(chosen_scores, np.float32(0.0))
        out[f"elbow_{side}"] = (chosen, chosen_scores)
        elbows[side] = chosen
    found = _far_borders(moving, np.vstack(list(elbows.values())), shapes, min_fill)
    for first, side in zip((0, len(elbows["l"])), SIDES, strict=True):
        skin, skin_scores = wrist_candidates(blobs, girdle.shoulder(side), reach_of_upper_arm * girdle.upper_arm)
        points, scores, _ = _of_pivots(found, first, len(elbows[side]))
        # Skin wrists rank above every motion one (fill ≤ 1): HAND_SCORE + likelihood.
        out[f"wrist_{side}"] = suppress_near(
            np.vstack([skin, points]).astype(np.float32),
            np.concatenate([HAND_SCORE + skin_scores, scores]).astype(np.float32), radius, max_wrists,
        )
    return out


def empty_candidates(strategy: str) -> Candidates:
    """Candidates with every joint present and no states: a frame without a face."""
    empty = joint_candidates(np.zeros((0, 2)), np.zeros(0))
    return Candidates(strategy=strategy, joints={name: empty for name in CANDIDATE_JOINTS})


class DetectedParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    view: str = Field("auto", pattern="^(auto|front|left|right)$", description="girdle view; auto = the face's")
    n_angles: int = Field(36, ge=4, description="rectangle rotations about each shoulder")
    length_of_upper_arm: float = Field(1.15, gt=0, description="rectangle length / upper-arm length")
    width_of_arm: float = Field(1.0, gt=0, description="rectangle width / upper-arm width")
    min_fill: float = Field(0.04, ge=0, le=1, description="least share of a rectangle filled by motion")
    reach_of_upper_arm: float = Field(2.6, gt=0, description="wrists within this × upper arm of the shoulder")
    rest_candidate: bool = Field(True, description="add the hanging-arm elbow to every frame")
    hypotheses: bool = Field(True, description="also search about leaned, bent and turned girdles")
    suppress_of_upper_arm: float = Field(0.3, ge=0, description="candidates closer than this × upper arm merge")
    max_elbows: int = Field(32, ge=1, description="most elbow candidates per side (inference costs K²)")
    max_wrists: int = Field(32, ge=1, description="most wrist candidates per side")


class DetectedCandidates(Node):
    """Joint candidates from features: girdle shoulders, motion-rectangle elbows, skin-blob wrists."""

    name = "candidates.detected"
    kind = Kind.PER_FRAME
    inputs = {
        "faces": Input(Faces),
        "energy": Input(Mask, doc="motion-energy image E_τ"),
        "blobs": Input(SkinBlobs),
        "view": Input(ViewLabel, required=False, doc="overrides the view the face implies"),
    }
    outputs = {"candidates": Output(Candidates)}
    Params: ClassVar[type[BaseModel]] = DetectedParams
    doc = "Detected candidate states of the arm joints (paper 000, §4.1.2)."

    def process(
        self, frame: int, faces: Faces, energy: Mask, blobs: SkinBlobs, view: ViewLabel | None = None
    ) -> dict[str, Candidates]:
        if not faces.faces:
            return {"candidates": empty_candidates("detected")}
        p = self.params
        girdle = face_girdle(faces.faces[0], chosen_view(p.view, view))
        found = detected_candidates(
            girdle, np.array(faces.faces[0].centre), energy.mask, blobs.blobs, n_angles=p.n_angles,
            length_of_upper_arm=p.length_of_upper_arm, width_of_arm=p.width_of_arm,
            min_fill=p.min_fill, reach_of_upper_arm=p.reach_of_upper_arm, rest_candidate=p.rest_candidate,
            hypotheses=p.hypotheses, suppress_of_upper_arm=p.suppress_of_upper_arm,
            max_elbows=p.max_elbows, max_wrists=p.max_wrists,
        )
        joints = {name: joint_candidates(*found[name]) for name in CANDIDATE_JOINTS}
        return {"candidates": Candidates(strategy="detected", joints=joints)}


def chosen_view(param: str, label: ViewLabel | None) -> str | None:
    """The girdle's view: a fixed param, else an upstream view label, else None (the face's)."""
    if param != "auto":
        return param
    if label is not None and label.view in ("front", "left", "right"):
        return label.view
    return None
