"""Body-part hints from silhouettes: background subtraction and W4's shape analysis.

For video from a fixed (or shaking, hand-held) camera, people are found as foreground blobs and
their head, hands, feet and torso read off the silhouette's outline, the approach of W4
(Haritaoglu, Harwood & Davis, "W4: real-time surveillance of people and their activities",
IEEE PAMI 22(8), 2000, Sec. 5): points of the boundary whose distance from the centroid is a local
maximum are the silhouette's extremities; the one on top near the body's vertical axis is the
head, those at the bottom the feet, those sticking out sideways at mid-height the hands, and the
centroid the torso.

Paper 001 chose a feature-based detector over this because its camera moves; here a moving camera
is met half-way: each frame is registered to a reference frame by a RANSAC homography on tracked
corners before the background model sees it, which absorbs hand-held shake (not free panning).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d

from plugins.messages import BodyPart, BodyPartHints, Frame, Mask, PersonHints, Pose2D
from workbench import Input, Kind, Node, Output


def estimate_camera_motion(
    previous_grey: np.ndarray,
    grey: np.ndarray,
    static: np.ndarray | None = None,
    max_corners: int = 400,
) -> np.ndarray:
    """Homography taking pixels of ``grey`` to the same scene points in ``previous_grey``.

    Shi-Tomasi corners of the previous frame are followed by pyramidal Lucas-Kanade flow and a
    homography is fitted by RANSAC, which treats the moving people as outliers. Returns the
    identity when too few corners survive to fit one.

    Parameters
    ----------
    previous_grey, grey : ndarray of uint8, shape (H, W)
    static : ndarray of uint8, shape (H, W), optional
        Where corners may be taken in ``previous_grey`` (non-zero): away from people, whose
        corners would bias the fit.
    max_corners : int

    Returns
    -------
    ndarray, shape (3, 3)
    """
    corners = cv2.goodFeaturesToTrack(previous_grey, max_corners, 0.01, 10, mask=static)
    if corners is None or len(corners) < 8:
        return np.eye(3)
    moved, status, _ = cv2.calcOpticalFlowPyrLK(
        previous_grey, grey, corners, None, winSize=(21, 21), maxLevel=3
    )
    tracked = status[:, 0] == 1
    if tracked.sum() < 8:
        return np.eye(3)
    homography, _ = cv2.findHomography(moved[tracked], corners[tracked], cv2.RANSAC, 1.5)
    return np.eye(3) if homography is None else homography


class StabilisedBackground:
    """A MOG2 background model (Zivkovic 2004) seen through camera-motion compensation.

    The model lives in the coordinates of the first frame. Each new frame is registered to a
    running average of the registered background (starting from the previous frame's
    registration), so errors do not accumulate as they would when chaining frame-to-frame
    motions; the mixture model classifies the registered frame and the foreground is warped back.
    MOG2's shadow label (pixels darker than the background by a bounded ratio, Prati et al. 2003)
    counts as background.
    """

    def __init__(
        self, history: int = 500, variance_threshold: float = 12.0, compensate_motion: bool = True
    ) -> None:
        self.model = cv2.createBackgroundSubtractorMOG2(
            history=history, varThreshold=variance_threshold, detectShadows=True
        )
        self.compensate_motion = compensate_motion
        self.to_reference = np.eye(3)
        self.static_reference: np.ndarray | None = None
        self.reference_grey: np.ndarray | None = None

    def foreground(self, image: np.ndarray, learning_rate: float = -1.0) -> np.ndarray:
        """The H×W uint8 {0, 1} foreground mask of the next frame of the stream.

        ``learning_rate`` -1 lets MOG2 pick ``1 / min(frames seen, history)``: fast while the model
        is young, which also absorbs a slow person within frames; pass a fixed rate after warm-up.
        """
        if not self.compensate_motion:
            return (self.model.apply(image, learningRate=learning_rate) == 255).astype(np.uint8)
        height, width = image.shape[:2]
        if self.reference_grey is not None:
            # Registered first by the last frame's motion, the frame is only a shake away from
            # the reference; the flow finds that residual.
            guess = cv2.warpPerspective(
                cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), self.to_reference, (width, height),
                borderMode=cv2.BORDER_REPLICATE,
            )
            residual = estimate_camera_motion(
                self.reference_grey.astype(np.uint8), guess, self.static_reference
            )
            self.to_reference = residual @ self.to_reference
        registered = cv2.warpPerspective(
            image, self.to_reference, (width, height), borderMode=cv2.BORDER_REPLICATE
        )
        label = self.model.apply(registered, learningRate=learning_rate)
        moving = (label == 255).astype(np.uint8)
        # Corners and the running average come from the scene this frame sees, not from the
        # smeared border that fills the part of the reference it does not (a fifth of the real
        # clip's frames, whose camera drifts 50-80 px from the first one).
        seen = cv2.warpPerspective(
            np.ones((height, width), np.uint8), self.to_reference, (width, height),
            flags=cv2.INTER_NEAREST,
        )
        self.static_reference = (
            (cv2.dilate(moving, np.ones((15, 15), np.uint8)) == 0)
            & (cv2.erode(seen, np.ones((5, 5), np.uint8)) > 0)
        ).astype(np.uint8)
        registered_grey = cv2.cvtColor(registered, cv2.COLOR_BGR2GRAY).astype(np.float32)
        if self.reference_grey is None:
            self.reference_grey = registered_grey
        else:
            cv2.accumulateWeighted(registered_grey, self.reference_grey, 0.1, self.static_reference)
        return cv2.warpPerspective(
            moving,
            np.linalg.inv(self.to_reference),
            (width, height),
            flags=cv2.INTER_NEAREST,
            borderValue=0,
        )


def clean_mask(mask: np.ndarray, open_size: int, close_size: tuple[int, int]) -> np.ndarray:
    """Morphological clean-up: an opening drops speckle, then a tall closing joins a person's
    fragments (limbs split from the torso by background-coloured clothing) into one blob."""
    opened = cv2.morphologyEx(
        mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_size, open_size))
    )
    return cv2.morphologyEx(
        opened, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, close_size)
    )


@dataclass(frozen=True)
class Blob:
    """One person-like foreground region (a component, or a stack of them): its box (x, y, w, h),
    centroid, area and outline (N×2)."""

    box: tuple[int, int, int, int]
    centroid: np.ndarray
    axis_x: float  # median column of the blob's pixels: the body's vertical axis
    area: int
    contour: np.ndarray
    solidity: float  # outline's area (a joined stack's bridged) over its convex hull's


def stacked_groups(
    stats: np.ndarray, max_gap: float = 0.3, min_overlap: float = 0.5
) -> list[list[int]]:
    """Components that are pieces of one body stacked one above the other, as groups of indices.

    Background subtraction cuts a person across where their clothes match the background (a dark
    coat against a dark shop front): the head and chest come out as one blob, the legs as another,
    and each alone is too small or too squat to be a person. Two boxes join when they overlap
    horizontally by at least ``min_overlap`` of the narrower one's width and the vertical gap
    between them is at most ``max_gap`` of their joint height, one pair at a time and the joined
    box tested again, so a body cut twice joins whole. The gap is scale-free, unlike a morphological closing's fixed kernel, which
    bridges a near person's cut less often than a far one's.

    Parameters
    ----------
    stats : ndarray, shape (N, 4)
        Boxes ``(x, y, w, h)``.

    Returns
    -------
    list of list of int
        Every index in exactly one group, each group sorted.
    """
    boxes = np.asarray(stats, dtype=np.float64).reshape(-1, 4).copy()
    groups = [[index] for index in range(len(boxes))]
    while len(boxes) > 1:
        x, y, w, h = boxes.T
        right, bottom = x + w, y + h
        overlap = np.minimum(right[:, None], right[None, :]) - np.maximum(x[:, None], x[None, :])
        gap = np.maximum(y[:, None], y[None, :]) - np.minimum(bottom[:, None], bottom[None, :])
        joint = np.maximum(bottom[:, None], bottom[None, :]) - np.minimum(y[:, None], y[None, :])
        narrower = np.minimum(w[:, None], w[None, :])
        join = np.triu((overlap >= min_overlap * narrower) & (gap <= max_gap * joint), k=1)
        if not join.any():
            break
        # One join at a time, then test again: the joined box may reach a third piece.
        a, b = np.argwhere(join)[0]
        low = np.minimum(boxes[a, :2], boxes[b, :2])
        high = np.maximum(boxes[a, :2] + boxes[a, 2:], boxes[b, :2] + boxes[b, 2:])
        boxes[a] = np.concatenate([low, high - low])
        groups[a] += groups[b]
        boxes = np.delete(boxes, b, axis=0)
        del groups[b]
    return [sorted(group) for group in groups]


def person_blobs(
    mask: np.ndarray,
    min_area: int,
    min_aspect: float = 1.1,
    max_aspect: float = 5.0,
    max_gap: float = 0.0,
) -> list[Blob]:
    """Connected components, or stacks of them, that could be a standing person, left to right.

    With ``max_gap`` > 0, components at least a quarter of ``min_area`` are first joined into
    bodies by :func:`stacked_groups`; the pieces of a group are bridged by a vertical closing over
    the gap, so the group has one outline. A blob is kept when its area is at least ``min_area``
    pixels and its height-to-width ratio lies in ``[min_aspect, max_aspect]``.
    """
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    pieces = [index for index in range(1, count) if stats[index, 4] >= min_area / 4]
    groups = (
        [[pieces[i] for i in group] for group in stacked_groups(stats[pieces, :4], max_gap)]
        if max_gap > 0
        else [[index] for index in pieces]
    )
    blobs = []
    for group in groups:
        x = int(stats[group, 0].min())
        y = int(stats[group, 1].min())
        w = int((stats[group, 0] + stats[group, 2]).max()) - x
        h = int((stats[group, 1] + stats[group, 3]).max()) - y
        area = int(stats[group, 4].sum())
        if area < min_area or not min_aspect <= h / w <= max_aspect:
            continue
        inside = np.isin(labels[y : y + h, x : x + w], group).astype(np.uint8)
        outline = inside
        if len(group) > 1:
            bridge = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 2 * int(max_gap * h) + 1))
            outline = cv2.morphologyEx(inside, cv2.MORPH_CLOSE, bridge)
        contours, _ = cv2.findContours(outline, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        contour = max(contours, key=len)[:, 0, :].astype(np.float64) + (x, y)
        hull_area = cv2.contourArea(cv2.convexHull(contour.astype(np.float32)))
        rows, columns = np.nonzero(inside)
        blobs.append(
            Blob(
                box=(x, y, w, h),
                centroid=np.array([columns.mean() + x, rows.mean() + y]),
                axis_x=float(np.median(columns) + x),
                area=area,
                contour=contour,
                # Of the bridged outline: the cut a group was joined across is no hollow.
                solidity=min(1.0, int(outline.sum()) / max(hull_area, 1.0)),
            )
        )
    return sorted(blobs, key=lambda blob: blob.box[0])


def boundary_extremities(
    contour: np.ndarray, centroid: np.ndarray, window: float = 0.05, prominence: float = 0.15
) -> np.ndarray:
    """Outline points farthest from the centroid in their neighbourhood (W4 Sec. 5.1), as indices.

    The distance-from-centroid profile along the closed boundary is smoothed over 2.5% of its
    length; a point is an extremity when it is the profile's maximum within ``window`` of the
    boundary on either side and rises above the profile's minimum there by at least
    ``prominence`` times the largest distance (so a hand held out from the hip counts, a bump on
    the shoulder does not). A flat tip yields one extremity, at the middle of its plateau.

    Parameters
    ----------
    contour : ndarray, shape (N, 2)
        Closed boundary, in order.
    centroid : ndarray, shape (2,)
    window : float
        Neighbourhood half-width as a fraction of the boundary length.
    prominence : float
        Least rise above the neighbourhood's minimum, as a fraction of the largest distance.

    Returns
    -------
    ndarray of int
    """
    n_points = len(contour)
    distance = np.linalg.norm(contour - centroid, axis=1)
    smooth = uniform_filter1d(distance, max(1, n_points // 40), mode="wrap")
    size = max(3, 2 * int(window * n_points) + 1)
    peak = maximum_filter1d(smooth, size, mode="wrap")
    valley = minimum_filter1d(smooth, size, mode="wrap")
    top = (smooth >= peak - 1e-9) & (smooth - valley >= prominence * smooth.max())
    candidates = np.flatnonzero(top)
    if len(candidates) == 0:
        return candidates
    # Group maxima closer than the window along the (circular) boundary; keep each group's middle.
    gaps = np.diff(candidates, append=candidates[0] + n_points)
    ends = np.flatnonzero(gaps > size // 2)
    if len(ends) == 0:
        return candidates[len(candidates) // 2 : len(candidates) // 2 + 1]
    starts = np.roll(ends, 1) + 1
    lengths = (ends - starts) % len(candidates) + 1
    return candidates[(starts + lengths // 2) % len(candidates)]


def blob_quality(blob: Blob) -> float:
    """How person-like a blob is, in [0, 1]: a standing person is about 2.7 times as tall as wide
    and fills most of its convex hull; fragments and merged groups score low on one or the other."""
    _, _, w, h = blob.box
    aspect = np.exp(-0.5 * (np.log(h / w / 2.7) / 0.45) ** 2)
    fill = np.clip((blob.solidity - 0.35) / 0.45, 0.0, 1.0)
    return float(np.sqrt(aspect * fill))


FOOT_ZONE = 0.85
"""Feet are extremities below this share of the box height: a foot in stride rises about 0.1
statures, while the bottom quarter (W4's zone) also takes the lower end of a bag, a hand or a
mask fragment beside the legs (measured on the real clip's frames)."""


def silhouette_parts(blob: Blob) -> list[tuple[str, float, float, float]]:
    """Head, hands, feet and torso of one silhouette as ``(name, x, y, reliability)`` (W4 Sec. 5).

    Extremities (:func:`boundary_extremities`) are classed by their position in the blob's box,
    relative to the body's vertical axis (the median column) and in units of the box height:
    the head is the extremity in the top quarter nearest the axis (else the highest boundary
    point, nearest the axis among equals); feet are the extremities below ``FOOT_ZONE`` of the
    height (else the lowest point), at most the two farthest apart; hands are extremities
    between 20% and 70% of the height lying more than 0.15 heights off the axis, at most one per
    side; the torso is the centroid.
    Sides are named as for a person facing the camera (their right on the image's left); a
    silhouette cannot tell front from back, and the ragdoll's ray choice tolerates swaps.
    Reliability is the blob's :func:`blob_quality` times the extremity's distance from the
    centroid relative to the farthest one (halved for a fallback point).
    """
    x0, y0, _, h = blob.box
    quality = blob_quality(blob)
    contour = blob.contour
    distance = np.linalg.norm(contour - blob.centroid, axis=1)
    prominence = distance / max(distance.max(), 1e-9)
    extremities = boundary_extremities(contour, blob.centroid)
    height_frac = (contour[:, 1] - y0) / h
    across = (contour[:, 0] - blob.axis_x) / h
    parts: list[tuple[str, float, float, float]] = []

    def add(name: str, index: int, fallback: bool = False) -> None:
        weight = 0.5 if fallback else 1.0
        parts.append(
            (
                name,
                float(contour[index, 0]),
                float(contour[index, 1]),
                quality * weight * float(prominence[index]),
            )
        )

    top = extremities[height_frac[extremities] < 0.25]
    if len(top):
        add("head", int(top[np.argmin(np.abs(across[top]))]))
    else:
        highest = np.flatnonzero(contour[:, 1] == contour[:, 1].min())
        add("head", int(highest[np.argmin(np.abs(across[highest]))]), fallback=True)

    bottom = extremities[height_frac[extremities] > FOOT_ZONE]
    if len(bottom) == 0:
        add("foot_r", int(np.argmax(contour[:, 1])), fallback=True)
    else:
        if len(bottom) > 2:
            xs = contour[bottom, 0]
            bottom = bottom[[int(np.argmin(xs)), int(np.argmax(xs))]]
        bottom = bottom[np.argsort(contour[bottom, 0])]
        for name, index in zip(("foot_r", "foot_l"), bottom, strict=False):
            add(name, int(index))
        if len(bottom) == 1:
            parts[-1] = ("foot_r" if across[bottom[0]] <= 0 else "foot_l", *parts[-1][1:])

    middle = extremities[(height_frac[extremities] > 0.2) & (height_frac[extremities] < 0.7)]
    for name, side in (("hand_r", -1.0), ("hand_l", 1.0)):
        out = middle[across[middle] * side > 0.15]
        if len(out):
            add(name, int(out[np.argmax(np.abs(across[out]))]))

    parts.append(("torso", float(blob.centroid[0]), float(blob.centroid[1]), quality))
    return anatomical_parts(parts, blob)


HEAD_TOP_TO_CENTRE = 0.065
"""Head top to the head's centre, in statures (Winter: centre 0.935 H, radius 0.065 H)."""
SOLE_TO_ANKLE = 0.039
"""Sole to ankle joint, in statures (Winter)."""
HAND_LENGTH = 0.108
"""Wrist to fingertip, in statures (Winter)."""
SHOULDER_HEIGHT = 0.818
"""Shoulder joint above the soles, in statures (Winter)."""


def anatomical_parts(
    parts: list[tuple[str, float, float, float]], blob: Blob
) -> list[tuple[str, float, float, float]]:
    """Silhouette extremities moved onto the points the hint names mean: joints and head centre.

    An outline's extremities are the head's top, the soles and the fingertips, but a hint names
    the head (its centre), a foot (the ankle) and a hand (the wrist), as the simulated detector and
    the ragdoll's anchors do. Left as they are, the hints span the whole stature while the anchors
    span 0.9 of it, so a ragdoll fitted to them sits 10% too close and keeps bending its limbs to
    reach them. The box height is taken as the stature: the head point moves down by the head's
    radius, the feet up by the ankle's height, and each hand a hand's length toward its shoulder
    (on the body's axis at shoulder height).
    """
    _, y0, _, h = blob.box
    shoulder = np.array([blob.axis_x, y0 + (1.0 - SHOULDER_HEIGHT) * h])
    moved = []
    for name, x, y, reliability in parts:
        if name == "head":
            y += HEAD_TOP_TO_CENTRE * h
        elif name.startswith("foot_"):
            y -= SOLE_TO_ANKLE * h
        elif name.startswith("hand_"):
            towards = shoulder - (x, y)
            step = min(HAND_LENGTH * h, float(np.linalg.norm(towards)))
            x, y = (np.array([x, y]) + step * towards / max(float(np.linalg.norm(towards)), 1e-9)).tolist()
        moved.append((name, float(x), float(y), reliability))
    return moved


def arm_parts(arms: Pose2D, box: tuple[float, float, float, float]) -> list[BodyPart]:
    """Arm joints of the upper-body pose whose arm centroid falls in ``box`` (grown by 20%)."""
    x, y, w, h = box
    grown = (x - 0.2 * w, y - 0.2 * h, x + 1.2 * w, y + 1.2 * h)
    rename = {"wrist_l": "hand_l", "wrist_r": "hand_r"}
    parts = []
    for person in arms.people:
        joints = {
            name: joint
            for name, joint in person.joints.items()
            if name in ("shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r")
        }
        if not joints:
            continue
        cx = np.mean([joint.x for joint in joints.values()])
        cy = np.mean([joint.y for joint in joints.values()])
        if grown[0] <= cx <= grown[2] and grown[1] <= cy <= grown[3]:
            parts += [
                BodyPart(
                    name=rename.get(name, name),
                    x=joint.x,
                    y=joint.y,
                    reliability=float(np.clip(joint.confidence, 0.0, 1.0)),
                )
                for name, joint in joints.items()
            ]
    return parts


class SilhouetteHints(Node):
    """Body-part hints per foreground blob, the W4 way; ids are blob indices (left to right)."""

    name = "hints.silhouette"
    kind = Kind.STREAM
    inputs = {
        "image": Input(Frame),
        "arms": Input(
            Pose2D, required=False, doc="upper-body joints to merge in (e.g. paper 000's)"
        ),
    }
    outputs = {
        "hints": Output(BodyPartHints, doc="one person per blob; wire through hints.track for ids"),
        "mask": Output(Mask, doc="the cleaned foreground mask"),
    }
    doc = "Background subtraction (MOG2, shake-compensated), blobs, W4 head/hands/feet/torso."

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        work_width: int = Field(
            640, ge=64, description="Frames wider than this are processed downscaled to it."
        )
        history: int = Field(500, ge=1, description="MOG2 history, frames.")
        learning_rate: float = Field(
            0.01, gt=0, le=1, description="MOG2 learning rate after warm-up (1/frames to adapt)."
        )
        variance_threshold: float = Field(12.0, gt=0, description="MOG2 squared Mahalanobis gate.")
        compensate_motion: bool = Field(True, description="Register frames to cancel camera shake.")
        warmup: int = Field(10, ge=0, description="Frames that only train the background.")
        open_size: int = Field(3, ge=1)
        close_size: tuple[int, int] = Field((5, 17), description="Closing kernel (w, h) in pixels.")
        min_area: float = Field(
            4e-4, gt=0, description="Smallest person blob, as a fraction of the frame area."
        )
        min_aspect: float = Field(1.1, gt=0, description="Smallest blob height/width.")
        max_aspect: float = Field(5.0, gt=0, description="Largest blob height/width.")
        max_gap: float = Field(
            0.3,
            ge=0,
            description="Join blobs stacked with a vertical gap up to this share of their height.",
        )
        stabilised: bool = Field(
            False,
            description="Report hints in the reference frame's pixels (camera shake and pan removed).",
        )

    def __init__(self, params, context):  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        self.background = StabilisedBackground(
            params.history, params.variance_threshold, params.compensate_motion
        )
        self.seen = 0

    def process(
        self, frame: int, image: Frame, arms: Pose2D | None = None
    ) -> dict[str, BodyPartHints | Mask]:
        full = image.image
        scale = min(1.0, self.params.work_width / full.shape[1])
        work = (
            full
            if scale == 1.0
            else cv2.resize(full, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        )
        self.seen += 1
        learning_rate = -1.0 if self.seen <= self.params.warmup else self.params.learning_rate
        mask = clean_mask(
            self.background.foreground(work, learning_rate),
            self.params.open_size,
            tuple(self.params.close_size),
        )
        people = []
        if self.seen > self.params.warmup:
            min_area = int(self.params.min_area * mask.size)
            blobs = person_blobs(
                mask, min_area, self.params.min_aspect, self.params.max_aspect, self.params.max_gap
            )
            for index, blob in enumerate(blobs):
                box = tuple(float(v) / scale for v in blob.box)
                parts = [
                    BodyPart(name=name, x=x / scale, y=y / scale, reliability=reliability)
                    for name, x, y, reliability in silhouette_parts(blob)
                ]
                if arms is not None:
                    parts += arm_parts(arms, box)
                if self.params.stabilised:
                    parts, box = self._to_reference(parts, box, scale)
                people.append(PersonHints(id=index, parts=parts, box=box))
        if scale != 1.0:
            mask = cv2.resize(mask, (full.shape[1], full.shape[0]), interpolation=cv2.INTER_NEAREST)
        return {"hints": BodyPartHints(people=people), "mask": Mask(mask=mask)}

    def _to_reference(
        self, parts: list[BodyPart], box: tuple[float, float, float, float], scale: float
    ) -> tuple[list[BodyPart], tuple[float, float, float, float]]:
        """Parts and box moved into the pixels of the background's reference frame.

        A hand-held camera shakes and pans by tens of pixels a second (this clip: 50 px in its
        first 10 frames), as much as a distant pedestrian walks; a consumer that assumes a still
        camera, as the ragdoll does, reads that motion as the person's. In the reference frame the
        scene stands still. The box becomes the extent of its moved corners.
        """
        to_reference = self.background.to_reference
        points = np.array([[part.x, part.y] for part in parts]).reshape(-1, 2)
        x, y, w, h = box
        corners = np.array([[x, y], [x + w, y], [x, y + h], [x + w, y + h]])
        moved = cv2.perspectiveTransform(
            np.concatenate([points, corners])[None] * scale, to_reference
        )[0] / scale
        low, high = moved[len(points):].min(axis=0), moved[len(points):].max(axis=0)
        parts = [
            part.model_copy(update={"x": float(px), "y": float(py)})
            for part, (px, py) in zip(parts, moved[: len(points)], strict=True)
        ]
        return parts, (float(low[0]), float(low[1]), float(high[0] - low[0]), float(high[1] - low[1]))
