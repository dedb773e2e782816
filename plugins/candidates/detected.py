"""Detected candidates (Gao & Shi, paper 000, §4.1.2, Fig. 6): the states of the arm-joint nodes.

- Shoulders: the girdle assumed from the face (:mod:`plugins.candidates.girdle`).
- Elbows: "we accumulate motion cues in rectangles with width approximate the width of upper arm,
  rotating around assumed shoulder joints. For each rectangle at a rotation angle, we ... find the
  major connected component of motion cues. The border of the connected component at far end from
  the shoulder joint is detected as a candidate elbow joint position."
- Wrists: "detected based on the color model obtained from face detection": the skin blobs outside
  the face within an arm's reach of the shoulder.
"""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.candidates.girdle import Girdle, face_girdle
from plugins.messages import Candidates, JointCandidates, Mask, ViewLabel
from plugins.messages.features import Faces, SkinBlob, SkinBlobs
from workbench import Input, Kind, Node, Output

SIDES = ("l", "r")
CANDIDATE_JOINTS = ("shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r")


def joint_candidates(points: np.ndarray, scores: np.ndarray) -> JointCandidates:
    return JointCandidates(
        points=np.asarray(points, np.float32).reshape(-1, 2), scores=np.asarray(scores, np.float32).reshape(-1)
    )


def rotated_rectangle_samples(
    centre: np.ndarray, angles: np.ndarray, length: int, width: int
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates of rectangles rotated about ``centre``, laid side by side in one image.

    Rectangle a starts at ``centre``, points along ``angles[a]`` (radians, image axes) for
    ``length`` px and is ``width`` px wide. Row r of the result is distance r from the centre; the
    rectangles occupy column blocks of ``width`` separated by one column that maps outside any
    image, so a connected-component pass over the sampled strip never joins two rectangles.

    Returns
    -------
    map_x, map_y : ndarray
        float32, shape ``length × (len(angles) · (width + 1))``, ready for :func:`cv2.remap`.
    """
    r = np.arange(length, dtype=np.float32)[:, None, None]
    u = (np.arange(width + 1, dtype=np.float32) - (width - 1) / 2)[None, None, :]
    c = np.cos(angles).astype(np.float32)[None, :, None]
    s = np.sin(angles).astype(np.float32)[None, :, None]
    map_x = centre[0] + r * c - u * s
    map_y = centre[1] + r * s + u * c
    map_x[..., width] = -1e6
    map_y[..., width] = -1e6
    shape = (length, len(angles) * (width + 1))
    return map_x.reshape(shape).astype(np.float32), map_y.reshape(shape).astype(np.float32)


def elbow_candidates(
    energy: np.ndarray,
    shoulder: np.ndarray,
    length: float,
    width: float,
    n_angles: int = 36,
    min_fill: float = 0.04,
) -> tuple[np.ndarray, np.ndarray]:
    """Elbow candidates from motion energy about one shoulder (Gao & Shi, §4.1.2, Fig. 6(a)).

    For each of ``n_angles`` rectangles of ``length × width`` px rotated about ``shoulder``, the
    major (largest) 8-connected component of motion pixels inside it is found; its far border from
    the shoulder — the farthest row it reaches, at the component's mean lateral offset — is an
    elbow candidate, scored by the share of the rectangle the component fills. All rectangles are
    sampled with one :func:`cv2.remap` and labelled in one connected-component pass.

    Parameters
    ----------
    energy : ndarray
        H×W motion-energy image E_τ (non-zero = motion).
    shoulder : ndarray
        (x, y) of the assumed shoulder.
    length, width : float
        Rectangle size: a little longer than the upper arm, about as wide.
    n_angles : int
        Rotation angles, evenly spaced over the full circle.
    min_fill : float
        Least share of the rectangle the major component must fill to give a candidate.

    Returns
    -------
    points : ndarray
        K×2 float32 (x, y), K ≤ n_angles.
    scores : ndarray
        K float32 in (0, 1].
    """
    rows, cols = max(2, int(round(length))), max(1, int(round(width)))
    angles = np.linspace(0.0, 2 * np.pi, n_angles, endpoint=False)
    map_x, map_y = rotated_rectangle_samples(np.asarray(shoulder, np.float32), angles, rows, cols)
    strip = cv2.remap(
        (np.asarray(energy) > 0).astype(np.uint8), map_x, map_y, cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_CONSTANT, borderValue=0,
    )
    count, _, stats, centroids = cv2.connectedComponentsWithStats(strip, connectivity=8)
    if count <= 1:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    stats, centroids = stats[1:], centroids[1:]
    area = stats[:, cv2.CC_STAT_AREA]
    rectangle = stats[:, cv2.CC_STAT_LEFT] // (cols + 1)
    # The major component of each rectangle: sort by (rectangle, area) and keep each group's last.
    order = np.lexsort((area, rectangle))
    last = np.r_[rectangle[order][1:] != rectangle[order][:-1], True]
    major = order[last]
    major = major[area[major] >= min_fill * rows * cols]
    far = (stats[major, cv2.CC_STAT_TOP] + stats[major, cv2.CC_STAT_HEIGHT] - 1).astype(np.float32)
    lateral = (centroids[major, 0] - rectangle[major] * (cols + 1) - (cols - 1) / 2).astype(np.float32)
    theta = angles[rectangle[major]]
    points = np.stack(
        [
            shoulder[0] + far * np.cos(theta) - lateral * np.sin(theta),
            shoulder[1] + far * np.sin(theta) + lateral * np.cos(theta),
        ],
        axis=1,
    ).astype(np.float32)
    return points, (area[major] / (rows * cols)).astype(np.float32)


def suppress_near(points: np.ndarray, scores: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Greedy non-maximum suppression: drop candidates within ``radius`` of a better one."""
    order = np.argsort(-scores, kind="stable")
    points, scores = points[order], scores[order]
    close = np.linalg.norm(points[:, None] - points[None], axis=-1) < radius
    keep = np.ones(len(points), bool)
    for i in range(len(points)):
        if keep[i]:
            keep[i + 1 :] &= ~close[i, i + 1 :]
    return points[keep], scores[keep]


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
    energy: np.ndarray,
    blobs: list[SkinBlob],
    *,
    n_angles: int = 36,
    length_of_upper_arm: float = 1.15,
    width_of_arm: float = 1.0,
    min_fill: float = 0.04,
    reach_of_upper_arm: float = 2.6,
    rest_candidate: bool = True,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """All detected candidates of one frame, per joint name, as ``(points K×2, scores K)``.

    ``rest_candidate`` adds, per elbow, the pose assumption's hanging arm (straight below the
    shoulder, score 0), so a still arm — no motion, hence no motion candidate — keeps a state.
    """
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for side in SIDES:
        shoulder = girdle.shoulder(side)
        out[f"shoulder_{side}"] = (shoulder[None].astype(np.float32), np.ones(1, np.float32))
        points, scores = elbow_candidates(
            energy, shoulder, length_of_upper_arm * girdle.upper_arm,
            width_of_arm * girdle.arm_width, n_angles, min_fill,
        )
        points, scores = suppress_near(points, scores, 0.5 * girdle.arm_width)
        if rest_candidate:
            rest = shoulder + np.array([0.0, girdle.upper_arm])
            points = np.vstack([points, rest[None]]).astype(np.float32)
            scores = np.append(scores, np.float32(0.0))
        out[f"elbow_{side}"] = (points, scores)
        out[f"wrist_{side}"] = wrist_candidates(blobs, shoulder, reach_of_upper_arm * girdle.upper_arm)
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
            girdle, energy.mask, blobs.blobs, n_angles=p.n_angles,
            length_of_upper_arm=p.length_of_upper_arm, width_of_arm=p.width_of_arm,
            min_fill=p.min_fill, reach_of_upper_arm=p.reach_of_upper_arm, rest_candidate=p.rest_candidate,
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
