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
    """The motion pixels of ``energy`` as uint8 0/1, the image :func:`far_borders` samples (the
    comparison's bytes as they are, not a converted copy)."""
    return (np.asarray(energy) > 0).view(np.uint8)


@dataclass(frozen=True)
class Rectangles:
    """The sample offsets of :func:`far_borders`' rotated rectangles, made once a frame for all
    pivots: ``offsets`` R × (A·U·2), each row's (dx, dy) pairs angle by angle (rows outermost,
    so that every per-row step of :func:`_far_borders` runs over all rectangles at once);
    ``across`` 2 × U, the weights that sum a row's samples (ones) and their lateral offsets;
    rows ``step`` px apart; the angles' cosines and sines."""

    cos: np.ndarray
    sin: np.ndarray
    offsets: np.ndarray
    across: np.ndarray
    step: float


def rectangles(length: float, width: float, n_angles: int, samples_across: int = SAMPLES_ACROSS) -> Rectangles:
    """The :class:`Rectangles` of :func:`far_borders` with these parameters."""
    angles = np.linspace(0.0, 2 * np.pi, n_angles, endpoint=False)
    step = max(1.0, width / samples_across)
    dx, dy, u = rectangle_offsets(angles, length, width, step)
    offsets = np.stack([dx, dy], axis=-1).transpose(1, 0, 2, 3).reshape(dx.shape[1], -1)
    return Rectangles(np.cos(angles), np.sin(angles), offsets, np.stack([np.ones_like(u), u]), step)


def _far_borders(
    moving: np.ndarray, pivots: np.ndarray, shapes: Rectangles, min_fill: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`far_borders` on the :func:`motion_mask` ``moving`` and the rectangles ``shapes``.

    Rectangle ``k`` is pivot ``k // A`` at angle ``k % A``. Its samples are taken row by row
    (R × rectangles × U), so the sums across, the runs and the running sums along each rectangle
    are whole-array steps over all rectangles, not a short loop per rectangle.
    """
    pivots = np.asarray(pivots, np.float32).reshape(-1, 2)
    empty = np.zeros((0, 2), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int64)
    if len(pivots) == 0:
        return empty
    n_rows, n_across = len(shapes.offsets), len(shapes.across[0])
    n_angles = shapes.offsets.shape[1] // (2 * n_across)
    n_rects = len(pivots) * n_angles
    # Row by row of all rectangles: one addition of each pivot, repeated as (x, y) pairs, places
    # both coordinates of the row's samples (remap's two-channel map, pivots × angles × across),
    # and their sums give each rectangle's motion pixels in the row and the sum of their lateral
    # offsets. A row at a time keeps the map small and reused: a map of every sample at once is
    # a megabyte of fresh memory, whose page faults cost as much as the remap.
    rows = np.empty((2, n_rows, n_rects), np.float32)
    repeated, at = np.tile(pivots, n_angles * n_across), np.empty((len(pivots), shapes.offsets.shape[1]), np.float32)
    for row in range(n_rows):
        np.add(shapes.offsets[row], repeated, out=at)
        sampled = cv2.remap(
            moving, at.reshape(-1, n_across, 2), None, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        rows[:, row] = shapes.across @ sampled.T.astype(np.float32)
    # Runs of occupied rows: with a still row padded at both ends, occupancy changes at a run's
    # first row and after its last, alternately; listed rectangle by rectangle (the transpose),
    # the changes pair up start, end, start, end, …
    padded = np.zeros((n_rows + 2, n_rects), np.uint8)
    np.greater(rows[0], 0, out=padded[1:-1], casting="unsafe")
    changes = np.flatnonzero(cv2.transpose(np.not_equal(padded[1:], padded[:-1]).view(np.uint8)).view(bool))
    rect = changes[0::2] // (n_rows + 1)
    start, end = changes[0::2] - rect * (n_rows + 1), changes[1::2] - rect * (n_rows + 1) - 1
    at_start, at_end = start * n_rects + rect, end * n_rects + rect
    first_pixels, first_lateral = rows.reshape(2, -1)[:, at_start]
    # The rows become running sums down each rectangle, in place, added in the same order as
    # np.cumsum along it (each run's first row, needed as it was, is taken above).
    for row in range(1, n_rows):
        np.add(rows[:, row - 1], rows[:, row], out=rows[:, row])
    pixels, lateral_sum = rows.reshape(2, -1)
    area = pixels[at_end] - pixels[at_start] + first_pixels
    fill = area / float(n_rows * n_across)
    keep = fill >= min_fill
    if not keep.all():
        rect, end, area, fill, at_start, at_end, first_lateral = (
            part[keep] for part in (rect, end, area, fill, at_start, at_end, first_lateral)
        )
    if len(rect) == 0:
        return empty
    far = end.astype(np.float32) * np.float32(shapes.step)
    lateral = (lateral_sum[at_end] - lateral_sum[at_start] + first_lateral) / area
    pivot, angle = np.divmod(rect, n_angles)
    cos, sin = shapes.cos[angle], shapes.sin[angle]
    points = np.empty((len(rect), 2), np.float32)
    points[:, 0] = pivots[pivot, 0] + far * cos - lateral * sin
    points[:, 1] = pivots[pivot, 1] + far * sin + lateral * cos
    return points, fill, pivot


def _split(
    found: tuple[np.ndarray, np.ndarray, np.ndarray], count: int
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]:
    """The candidates of :func:`far_borders` about pivots ``0 … count − 1`` and about the rest,
    each part's pivot indices counted from its first pivot."""
    points, scores, pivot = found
    split = int(np.searchsorted(pivot, count))
    return (points[:split], scores[:split], pivot[:split]), (points[split:], scores[split:], pivot[split:] - count)


def suppress_near(
    points: np.ndarray, scores: np.ndarray, radius: float, limit: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Greedy non-maximum suppression: drop candidates within ``radius`` of a better one, then
    keep at most ``limit`` of the best (the inference costs K² per limb). ``scores`` are float32
    and not NaN; among equal scores the earlier candidate is the better."""
    if len(points) == 0:
        return points, scores
    return suppress_near_each([(points, scores)], radius, limit)[0]


def suppress_near_each(
    sets: list[tuple[np.ndarray, np.ndarray]], radius: float, limit: int | None = None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`suppress_near` of each ``(points, scores)`` of ``sets`` on its own, all in one pass:
    at this size the per-call cost is most of it."""
    points = np.concatenate([points for points, _ in sets])
    scores = np.concatenate([scores for _, scores in sets])
    group = np.repeat(np.arange(len(sets)), [len(points) for points, _ in sets])
    if len(points) == 0:
        return [(points, scores) for _ in sets]
    order = _best_first(scores)
    # Only the best candidate of each cell of side radius/√2 competes (two in one cell are within
    # the radius; greedy suppression is approximated).
    cell = np.floor(points / max(radius / np.sqrt(2.0), 1e-6)).astype(np.int64)
    left = order[_first_of_each((cell[:, 0] * 1_000_003 + cell[:, 1])[order], group[order], len(sets))]
    x, y, own = points[left, 0], points[left, 1], group[left]
    # The greedy pass takes the next ``block`` survivors at once, their distances to the later
    # survivors as bit masks over them (Python ints: bit i is left[i]; bits below the first tried
    # are dead), and walks them in order, so it makes a few numpy calls per block, not one per kept
    # candidate, and never forms the K × K distances. A set's candidates are no neighbours of
    # another's, and a set that is full leaves the walk.
    alive = (1 << len(left)) - 1
    members = [int.from_bytes(np.packbits(own == index, bitorder="little").tobytes(), "little") for index in range(len(sets))]
    kept: list[list[int]] = [[] for _ in sets]
    radius2 = radius * radius
    block = (32 if limit is None else limit) * len(sets)
    sets_of = own.tolist()
    while alive:
        tried = _lowest_bits(alive, block)
        first = int(tried[0])
        dx, dy = x[None, first:] - x[tried, None], y[None, first:] - y[tried, None]
        far = np.packbits(dx * dx + dy * dy >= radius2, axis=1, bitorder="little")
        row_bytes, far = far.shape[1], far.tobytes()
        for row, index in enumerate(tried.tolist()):
            if not alive >> index & 1:
                continue
            mine = kept[sets_of[index]]
            mine.append(index)
            beyond = int.from_bytes(far[row * row_bytes : (row + 1) * row_bytes], "little") << first
            alive &= (beyond | ~members[sets_of[index]]) & ~(1 << index)
            if len(mine) == limit:
                alive &= ~members[sets_of[index]]
    return [(points[left[chosen]], scores[left[chosen]]) for chosen in kept]


def _best_first(scores: np.ndarray) -> np.ndarray:
    """The stable descending order of float32 ``scores``: ``np.argsort(-scores, kind="stable")``.

    Each score's bits, turned into an integer of the same order, and its index make one int64
    key per candidate, all distinct, so numpy's fast unstable sort gives the stable order.
    """
    bits = (scores.astype(np.float32) + np.float32(0.0)).view(np.int32)  # -0 → +0
    descending = ~(bits ^ ((bits >> 31) & 0x7FFFFFFF))
    return np.sort((descending.astype(np.int64) << 32) | np.arange(len(scores))) & 0xFFFFFFFF


_INT64_MAX = int(np.iinfo(np.int64).max)


def _first_of_each(keys: np.ndarray, groups: np.ndarray, n_groups: int) -> np.ndarray:
    """The indices of the first occurrence of each distinct (group, key) of the int64 ``keys``
    and ``groups`` (0 … n_groups − 1), ascending."""
    index_bits = len(keys).bit_length()
    if max(-int(keys.min()), int(keys.max())) >= (_INT64_MAX >> index_bits) // n_groups - 1:
        # Cells too many to pair with the indices in one int64.
        _, first = np.unique(np.stack([groups, keys], axis=1), axis=0, return_index=True)
        return np.sort(first)
    # (Key, group) above the index bits: distinct, ordered by key, group and index, so a fast
    # sort puts each pair's occurrences together, its first ahead.
    paired = np.sort(((keys * n_groups + groups) << index_bits) | np.arange(len(keys)))
    pair = paired >> index_bits
    first = np.ones(len(keys), bool)
    np.not_equal(pair[1:], pair[:-1], out=first[1:])
    return np.sort(paired[first] & ((1 << index_bits) - 1))


def _lowest_bits(mask: int, count: int) -> np.ndarray:
    """The positions of the lowest ``count`` set bits of ``mask``, ascending."""
    as_bytes = np.frombuffer(mask.to_bytes((mask.bit_length() + 7) // 8, "little"), np.uint8)
    return np.flatnonzero(np.unpackbits(as_bytes, bitorder="little"))[:count]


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
    if hypotheses:
        girdles, priors = girdle_hypotheses(girdle, head)
    else:
        girdles, priors = np.stack([girdle.left, girdle.right])[None], np.ones(1)
    priors = priors.astype(np.float32)
    length, width = length_of_upper_arm * girdle.upper_arm, width_of_arm * girdle.arm_width
    radius = suppress_of_upper_arm * girdle.upper_arm
    moving, shapes = motion_mask(energy), rectangles(length, width, n_angles)
    # Both arms' rectangles go through one far_borders call per joint, the per-call cost being
    # most of it at this size; its candidates come pivot by pivot, so each side's are its pivots'.
    shoulders = girdles.transpose(1, 0, 2).astype(np.float32)
    by_side = _split(_far_borders(moving, shoulders.reshape(-1, 2), shapes, min_fill), len(girdles))
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    kept = suppress_near_each([(side_shoulders, priors) for side_shoulders in shoulders], radius)
    out.update((f"shoulder_{side}", found) for side, found in zip(SIDES, kept, strict=True))
    kept = suppress_near_each([(points, scores * priors[pivot]) for points, scores, pivot in by_side], radius, max_elbows)
    elbows: dict[str, np.ndarray] = {}
    for side, (chosen, chosen_scores) in zip(SIDES, kept, strict=True):
        if rest_candidate:
            rest = girdle.shoulder(side) + np.array([0.0, girdle.upper_arm])
            chosen = np.vstack([chosen, rest[None]]).astype(np.float32)
            chosen_scores = np.append(chosen_scores, np.float32(0.0))
        out[f"elbow_{side}"] = (chosen, chosen_scores)
        elbows[side] = chosen
    by_side = _split(_far_borders(moving, np.vstack([elbows[side] for side in SIDES]), shapes, min_fill), len(elbows["l"]))
    wrists = []
    for side, (points, scores, _) in zip(SIDES, by_side, strict=True):
        skin, skin_scores = wrist_candidates(blobs, girdle.shoulder(side), reach_of_upper_arm * girdle.upper_arm)
        # Skin wrists rank above every motion one (fill ≤ 1): HAND_SCORE + likelihood.
        wrists.append((
            np.vstack([skin, points]).astype(np.float32),
            np.concatenate([HAND_SCORE + skin_scores, scores]).astype(np.float32),
        ))
    out.update((f"wrist_{side}", found) for side, found in zip(SIDES, suppress_near_each(wrists, radius, max_wrists), strict=True))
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
