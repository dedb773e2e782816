"""Face detection and tracking (Gao & Shi, paper 000, §4.1: "first, face detection is conducted").

Detection: OpenCV's Haar cascades (Viola & Jones 2001) — the frontal cascade, and the profile
cascade on the image and its mirror for turned views — on a CLAHE-equalised grey image. A global
histogram equalisation is avoided on purpose: on a bright room it crushes a small, dark face.
When no cascade fires (a rendered figure has a skin-coloured head but no face), the head is taken
as a compact, round blob of the generic skin prior.

Tracking (one person, the paper's assumption): a detection is accepted when it lies near the
constant-velocity prediction of the track; a missed detection is bridged by normalised
cross-correlation of the last detected face's template in a window around the prediction, for at
most ``max_missed`` frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import ClassVar, Literal

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.features.motion import grey_image
from plugins.features.skin import PRIOR_CRCB, crcb_likelihood
from plugins.messages import Frame
from plugins.messages.features import Face, Faces
from workbench import Context, Input, Kind, Node, Output

Box = tuple[float, float, float, float]

CASCADE_FILES = {
    "frontal": "haarcascade_frontalface_alt2.xml",
    "profile": "haarcascade_profileface.xml",
}

PROFILE_VIEWS = {"profile_right": "right", "profile_left": "left"}
"""OpenCV's profile cascade finds faces looking toward image-left: on the image itself that is a
person turned to their own right; on the mirrored image, one turned to their own left."""


@cache
def cascade(kind: str) -> cv2.CascadeClassifier:
    """The Haar cascade ``frontal`` or ``profile`` shipped in ``cv2.data.haarcascades``."""
    classifier = cv2.CascadeClassifier(cv2.data.haarcascades + CASCADE_FILES[kind])
    if classifier.empty():
        raise RuntimeError(f"OpenCV's {CASCADE_FILES[kind]} cascade could not be loaded")
    return classifier


OPENING = np.ones((3, 3), np.uint8)
"""Structuring element of the opening that removes single-pixel skin speckle."""


def equalised_grey(image: np.ndarray) -> np.ndarray:
    """Grey image with contrast-limited adaptive histogram equalisation (8×8 tiles, clip 2)."""
    return cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(grey_image(image))


@dataclass(frozen=True)
class Detection:
    box: Box
    score: float
    source: str

    @property
    def view(self) -> str:
        return PROFILE_VIEWS.get(self.source, "front")


def detect_faces(
    grey: np.ndarray,
    *,
    min_size: int = 16,
    max_size: int | None = None,
    scale_factor: float = 1.05,
    min_neighbors: int = 3,
    profiles: bool = True,
) -> list[Detection]:
    """Haar-cascade face detections (Viola & Jones 2001) on an equalised grey image, best first.

    The frontal cascade runs first; the profile cascade (on the image and on its mirror) only when
    the frontal one finds nothing, since a frontal face also fires the profile cascade weakly.
    ``score`` is the cascade's level weight (larger is more confident).
    """
    largest = max_size or min(grey.shape)

    def run(kind: str, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        boxes, _, weights = cascade(kind).detectMultiScale3(
            image, scaleFactor=scale_factor, minNeighbors=min_neighbors,
            minSize=(min_size, min_size), maxSize=(largest, largest), outputRejectLevels=True,
        )
        return np.asarray(boxes, float).reshape(-1, 4), np.asarray(weights, float).reshape(-1)

    boxes, weights = run("frontal", grey)
    found = [Detection(tuple(b), float(s), "frontal") for b, s in zip(boxes, weights, strict=False)]
    if not found and profiles:
        boxes, weights = run("profile", grey)
        found += [Detection(tuple(b), float(s), "profile_right") for b, s in zip(boxes, weights, strict=False)]
        boxes, weights = run("profile", np.ascontiguousarray(grey[:, ::-1]))
        width = grey.shape[1]
        found += [
            Detection((width - b[0] - b[2], b[1], b[2], b[3]), float(s), "profile_left")
            for b, s in zip(boxes, weights, strict=False)
        ]
    return sorted(found, key=lambda d: -d.score)  # type: ignore[arg-type]


def skin_head_detections(
    image: np.ndarray,
    *,
    min_area: float = 30.0,
    threshold: float = 0.5,
    min_fill: float = 0.55,
    max_aspect: float = 1.7,
) -> list[Detection]:
    """Heads as compact, round blobs of the generic skin prior, largest first.

    A sphere or a face seen from any side projects to a near-disc: its blob fills at least
    ``min_fill`` of its bounding box (π/4 ≈ 0.79 for a disc) and has an aspect ratio under
    ``max_aspect``; a forearm does neither. ``score`` is the blob's fill ratio.
    """
    skin = (crcb_likelihood(image, PRIOR_CRCB) >= threshold).astype(np.uint8)
    skin = cv2.morphologyEx(skin, cv2.MORPH_OPEN, OPENING)
    _, _, stats, _ = cv2.connectedComponentsWithStats(skin, connectivity=8)
    x, y, w, h, area = (stats[1:, i].astype(float) for i in range(5))
    fill = area / np.maximum(w * h, 1)
    aspect = np.maximum(w, h) / np.maximum(np.minimum(w, h), 1)
    ok = (area >= min_area) & (fill >= min_fill) & (aspect <= max_aspect)
    order = np.argsort(-area[ok])
    boxes = np.stack([x, y, w, h], axis=1)[ok][order]
    return [Detection(tuple(b), float(f), "skin_head") for b, f in zip(boxes, fill[ok][order], strict=False)]


def match_template(grey: np.ndarray, template: np.ndarray, centre: tuple[float, float], radius: float) -> tuple[Box, float]:
    """Best normalised cross-correlation of ``template`` within ``radius`` px of ``centre``.

    Returns the matched box ``(x, y, w, h)`` and its correlation in [−1, 1] (−1 when the search
    window falls outside the image).
    """
    th, tw = template.shape
    height, width = grey.shape
    x0 = int(max(0, round(centre[0] - tw / 2 - radius)))
    y0 = int(max(0, round(centre[1] - th / 2 - radius)))
    x1 = int(min(width, round(centre[0] + tw / 2 + radius)))
    y1 = int(min(height, round(centre[1] + th / 2 + radius)))
    if x1 - x0 < tw or y1 - y0 < th:
        return (centre[0] - tw / 2, centre[1] - th / 2, float(tw), float(th)), -1.0
    scores = cv2.matchTemplate(grey[y0:y1, x0:x1], template, cv2.TM_CCOEFF_NORMED)
    _, best, _, (bx, by) = cv2.minMaxLoc(scores)
    return (float(x0 + bx), float(y0 + by), float(tw), float(th)), float(best)


def _centre(box: Box) -> np.ndarray:
    return np.array([box[0] + box[2] / 2, box[1] + box[3] / 2])


class FaceTrackParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    min_size: int = Field(16, ge=8, description="least face side, pixels (cascade window)")
    max_size: float = Field(0.3, gt=0.0, le=1.0, description="largest face side, share of the image's shorter side")
    scale_factor: float = Field(1.05, gt=1.0, description="cascade image-pyramid step")
    min_neighbors: int = Field(3, ge=0, description="cascade detections merged into one face")
    profiles: bool = Field(True, description="also run the profile cascade, for turned views")
    fallback: Literal["none", "skin_head"] = Field(
        "skin_head", description="when no cascade fires, take the head as a round skin blob"
    )
    min_head_area: float = Field(30.0, ge=1.0, description="least skin-head blob area, pixels")
    gate: float = Field(1.0, gt=0.0, description="detections within gate × face width of the prediction continue the track")
    max_missed: int = Field(15, ge=0, description="frames a face is carried by template matching")
    min_match: float = Field(0.5, ge=-1.0, le=1.0, description="least template correlation to keep tracking")
    search_scale_factor: float = Field(1.2, gt=1.0, description="cascade pyramid step of full-frame searches")
    confirm: int = Field(2, ge=1, description="searches in a row that must see a face elsewhere to replace a skin-head track")
    redetect_every: int = Field(15, ge=1, description="frames between cascade runs about a skin head")
    search_every: int = Field(60, ge=1, description="frames between full-frame cascade searches while on a skin head or lost")
    size_smoothing: float = Field(0.5, ge=0.0, lt=1.0, description="weight of the old box size")


class FaceTracker:
    """The state of one tracked face; :meth:`step` consumes frames in order."""

    def __init__(self, params: FaceTrackParams) -> None:
        self.params = params
        self.box: Box | None = None
        self.velocity = np.zeros(2)
        self.template: np.ndarray | None = None
        self.source = "frontal"
        self.view = "front"
        self.missed = 0
        self.pending: Detection | None = None
        self.pending_count = 0
        self.frames_seen = 0
        self.lost_for = 0
        self.searched_elsewhere = False
        self.equalised: np.ndarray | None = None

    def _window(self, box: Box, shape: tuple[int, int]) -> tuple[int, int, int, int]:
        """The search window ``(x0, y0, x1, y1)`` about a box's predicted centre."""
        height, width = shape
        cx, cy = _centre(box) + self.velocity
        reach = 1.5 * max(box[2], box[3]) + self.params.min_size
        return (
            int(max(0, cx - reach)), int(max(0, cy - reach)),
            int(min(width, cx + reach)), int(min(height, cy + reach)),
        )

    def _cascades(self, image: np.ndarray, around: Box | None) -> list[Detection]:
        """Cascade detections in the whole frame (``around`` None) or in a window about ``around``
        for faces of about its size: a window is ~30× faster than a full frame, and a face of the
        right size elsewhere would not continue the track anyway."""
        p = self.params
        if self.equalised is None:
            # CLAHE is the dearest per-frame step: done only in frames whose cascades run.
            self.equalised = equalised_grey(image)
        grey = self.equalised
        height, width = grey.shape
        x0, y0, x1, y1 = 0, 0, width, height
        min_size, max_size = p.min_size, int(p.max_size * min(height, width))
        scale_factor = p.search_scale_factor
        if around is not None:
            x0, y0, x1, y1 = self._window(around, grey.shape)
            min_size = max(p.min_size, int(0.6 * around[2]))
            max_size = max(min_size, int(1.6 * around[2]))
            scale_factor = p.scale_factor
        window = grey[y0:y1, x0:x1]
        if min(window.shape) < min_size:
            return []
        return [
            Detection((d.box[0] + x0, d.box[1] + y0, d.box[2], d.box[3]), d.score, d.source)
            for d in detect_faces(
                np.ascontiguousarray(window), min_size=min_size, max_size=max_size,
                scale_factor=scale_factor, min_neighbors=p.min_neighbors, profiles=p.profiles,
            )
        ]

    def _detections(self, image: np.ndarray) -> list[Detection]:
        """This frame's detections, with each detector run only as often as it pays.

        A face track runs the cascades in a window about it every frame. A skin-head track (no
        cascade fires on it) runs them about the head every ``redetect_every`` frames, in case a
        real face turns up there, and over the whole frame every ``search_every`` frames, in case
        the head was a skin-coloured distractor; a face so seen elsewhere is looked for again about
        itself until it is confirmed. A lost track searches the whole frame every
        ``search_every`` frames. The skin-head fallback is cheap and runs whenever the cascades
        find nothing, about the track when there is one.
        """
        p = self.params
        self.frames_seen += 1
        self.searched_elsewhere = False
        self.equalised = None
        found: list[Detection] = []
        if self.box is None:
            self.lost_for += 1
            if (self.lost_for - 1) % p.search_every == 0:
                found = self._cascades(image, None)
        elif self.source != "skin_head":
            found = self._cascades(image, self.box)
        elif self.pending is not None:
            found = self._cascades(image, self.pending.box) + self._cascades(image, self.box)
            self.searched_elsewhere = True
        elif self.frames_seen % p.search_every == 0:
            found = self._cascades(image, None)
            self.searched_elsewhere = True
        elif self.frames_seen % p.redetect_every == 0:
            found = self._cascades(image, self.box)
        if not found and p.fallback == "skin_head":
            x0, y0, x1, y1 = (
                (0, 0, image.shape[1], image.shape[0]) if self.box is None else self._window(self.box, image.shape[:2])
            )
            # A track coasting out of the frame predicts a window wholly outside it: no head there.
            if x1 > x0 and y1 > y0:
                found = [
                    Detection((d.box[0] + x0, d.box[1] + y0, d.box[2], d.box[3]), d.score, d.source)
                    for d in skin_head_detections(image[y0:y1, x0:x1], min_area=p.min_head_area)
                ]
        return found

    def _accept(self, image: np.ndarray, detection: Detection) -> Face:
        p = self.params
        x, y, w, h = detection.box
        if self.box is not None:
            keep = p.size_smoothing
            w = keep * self.box[2] + (1 - keep) * w
            h = keep * self.box[3] + (1 - keep) * h
            centre = _centre(detection.box)
            self.velocity = 0.5 * self.velocity + 0.5 * (centre - _centre(self.box))
            x, y = centre[0] - w / 2, centre[1] - h / 2
        self.box = (x, y, w, h)
        ix, iy = int(round(x)), int(round(y))
        # Only the template's pixels are made grey: the whole frame's grey is wanted only to coast.
        patch = image[max(0, iy) : iy + int(round(h)), max(0, ix) : ix + int(round(w))]
        if min(patch.shape[:2]) >= 4:
            self.template = grey_image(patch).copy()
        self.source, self.view, self.missed, self.lost_for = detection.source, detection.view, 0, 0
        return Face(
            x=x, y=y, w=w, h=h, score=detection.score, source=detection.source,
            view=detection.view, encloses=self._encloses,
        )

    @property
    def _encloses(self) -> str:
        return "head" if self.source == "skin_head" else "face"

    def _lose(self) -> None:
        """End the track; the next one starts at rest, not at the speed this one ended with."""
        self.box = None
        self.velocity = np.zeros(2)

    def _coast(self, image: np.ndarray) -> Face | None:
        assert self.box is not None
        p = self.params
        self.missed += 1
        if self.missed > p.max_missed or self.template is None:
            return self._lose()
        predicted = _centre(self.box) + self.velocity
        # Template matching (normalised cross-correlation) needs no equalisation: plain grey.
        matched, score = match_template(
            grey_image(image), self.template, tuple(predicted), radius=0.5 * self.box[2] + 2
        )
        if score < p.min_match:
            return self._lose()
        self.velocity = 0.5 * self.velocity + 0.5 * (_centre(matched) - _centre(self.box))
        self.box = matched
        x, y, w, h = matched
        return Face(
            x=x, y=y, w=w, h=h, score=score, source="tracked", view=self.view, encloses=self._encloses
        )

    def step(self, image: np.ndarray) -> Face | None:
        """Detect and track in the next frame; the face, or None when there is none."""
        found = self._detections(image)
        if self.box is None:
            return self._accept(image, found[0]) if found else None
        predicted = _centre(self.box) + self.velocity
        size = self.box[2]
        near = [
            d for d in found
            if np.linalg.norm(_centre(d.box) - predicted) <= self.params.gate * size
            and 0.6 <= d.box[2] / size <= 1.6
        ]
        # Every search elsewhere updates the pending face, so a face that is not seen again is dropped.
        confirmed = self.source == "skin_head" and self.searched_elsewhere and self._confirmed_elsewhere(found)
        if near and not confirmed:
            return self._accept(image, min(near, key=lambda d: np.linalg.norm(_centre(d.box) - predicted)))
        if confirmed:
            # A real face, seen in consecutive frames, outranks a head guessed from skin colour.
            self._lose()
            return self._accept(image, found[0])
        return self._coast(image)

    def _confirmed_elsewhere(self, found: list[Detection]) -> bool:
        best = next((d for d in found if d.source != "skin_head"), None)
        if best is None:
            self.pending, self.pending_count = None, 0
            return False
        same = self.pending is not None and np.linalg.norm(
            _centre(best.box) - _centre(self.pending.box)
        ) <= 0.5 * best.box[2]
        self.pending, self.pending_count = best, (self.pending_count + 1 if same else 1)
        return self.pending_count >= self.params.confirm


class FaceTrack(Node):
    """The face of the (single) person, detected by Haar cascades and tracked over missed frames."""

    name = "features.face"
    kind = Kind.STREAM
    inputs = {"image": Input(Frame)}
    outputs = {"faces": Output(Faces, doc="the tracked face (empty when there is none)")}
    Params: ClassVar[type[BaseModel]] = FaceTrackParams
    doc = "Haar-cascade face detection with template tracking (paper 000, §4.1)."

    def __init__(self, params: FaceTrackParams, context: Context) -> None:
        super().__init__(params, context)
        self.tracker = FaceTracker(params)
        # Loading a cascade takes as long as running it on a frame: done here, not in a frame.
        cascade("frontal")
        if params.profiles:
            cascade("profile")

    def process(self, frame: int, image: Frame) -> dict[str, Faces]:
        face = self.tracker.step(image.image)
        return {"faces": Faces(faces=[face] if face is not None else [])}
