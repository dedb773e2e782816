"""Overlays of what the features found, as ``foxglove.ImageAnnotations``, and their PNG rendering.

Faces are yellow boxes, skin blobs magenta outlines with their principal axis, and candidates dots
coloured per joint (shoulders green, elbows blue, wrists red; the person's left lighter), one
``POINTS`` annotation per joint: uniform candidates are thousands of points a frame, and a
pydantic circle per dot cost ~12 ms a frame.
"""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from plugins.messages import Candidates
from plugins.messages.features import Faces, SkinBlobs
from workbench import Input, Kind, Node, Output
from workbench.foxglove import (
    Color,
    ImageAnnotations,
    Point2,
    PointsAnnotation,
    PointsAnnotationType,
    TextAnnotation,
    Time,
)

JOINT_COLOURS = {
    "shoulder_l": "#7CFC00", "shoulder_r": "#228B22",
    "elbow_l": "#00BFFF", "elbow_r": "#1E3CFF",
    "wrist_l": "#FF8080", "wrist_r": "#E00000",
}
FACE_COLOUR, BLOB_COLOUR = "#FFD700", "#FF00FF"
DOT_DIAMETER = 3.0
"""Candidate dots' diameter, pixels (a ``POINTS`` annotation's thickness is its points' size)."""

_COLOURS = {code: Color.hex(code) for code in (*JOINT_COLOURS.values(), FACE_COLOUR, BLOB_COLOUR, "#FFFFFF")}
"""The colours parsed once, not once per annotation."""

_POINTS = TypeAdapter(list[Point2])
"""Validates a frame's points in one call: ~2× faster than a ``Point2`` built per point."""


def _box_loop(x: float, y: float, w: float, h: float, stamp: Time, colour: str) -> PointsAnnotation:
    corners = [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]
    return PointsAnnotation(
        timestamp=stamp, type=PointsAnnotationType.LINE_LOOP, points=Point2.from_rows(corners),
        outline_color=_COLOURS[colour], thickness=1.0,
    )


def feature_annotations(
    time_ns: int, faces: Faces | None = None, blobs: SkinBlobs | None = None,
    candidates: Candidates | None = None,
) -> ImageAnnotations:
    """One frame's overlay of faces, skin blobs and candidates (any may be None)."""
    stamp = Time.from_ns(time_ns)
    points: list[PointsAnnotation] = []
    texts: list[TextAnnotation] = []
    for face in faces.faces if faces else []:
        points.append(_box_loop(face.x, face.y, face.w, face.h, stamp, FACE_COLOUR))
        texts.append(TextAnnotation(
            timestamp=stamp, position=Point2.xy(face.x, face.y - 2), text=f"{face.source} {face.view}",
            font_size=10.0, text_color=_COLOURS[FACE_COLOUR],
        ))
    for blob in blobs.blobs if blobs else []:
        points.append(_box_loop(*blob.box, stamp, BLOB_COLOUR))
        points.append(PointsAnnotation(
            timestamp=stamp, type=PointsAnnotationType.LINE_STRIP, points=Point2.from_rows(blob.ends),
            outline_color=_COLOURS[BLOB_COLOUR], thickness=1.0,
        ))
    shared: dict[int, list[Point2]] = {}
    for name, joint in (candidates.joints.items() if candidates else []):
        if not len(joint.points):
            continue
        # Uniform candidates give every joint the same grid array: its points are made once.
        rows = shared.get(id(joint.points))
        if rows is None:
            rows = shared[id(joint.points)] = _POINTS.validate_python(
                [{"x": x, "y": y} for x, y in joint.points.tolist()]
            )
        points.append(PointsAnnotation(
            timestamp=stamp, type=PointsAnnotationType.POINTS, points=rows,
            outline_color=_COLOURS[JOINT_COLOURS.get(name, "#FFFFFF")], thickness=DOT_DIAMETER,
        ))
    return ImageAnnotations(points=points, texts=texts)


def _bgr(colour: Color) -> tuple[int, int, int]:
    return int(round(colour.b * 255)), int(round(colour.g * 255)), int(round(colour.r * 255))


def draw_annotations(image: np.ndarray, annotations: ImageAnnotations, scale: int = 1) -> np.ndarray:
    """A copy of ``image`` (BGR, already enlarged ``scale`` times) with ``annotations`` painted."""
    out = image.copy()

    def px(point: Point2) -> tuple[int, int]:
        return int(round(point.x * scale)), int(round(point.y * scale))

    for shape in annotations.points:
        pts = np.array([px(p) for p in shape.points], np.int32).reshape(-1, 1, 2)
        colour, thickness = _bgr(shape.outline_color), max(1, int(round(shape.thickness)))
        if shape.type == PointsAnnotationType.POINTS:
            # A point's thickness is its diameter, scaled with the image like a circle's.
            radius = max(1, int(round(shape.thickness * scale / 2)))
            for (x, y) in pts[:, 0]:
                cv2.circle(out, (int(x), int(y)), radius, colour, -1, cv2.LINE_AA)
        elif shape.type == PointsAnnotationType.LINE_LIST:
            for a, b in zip(pts[0::2, 0], pts[1::2, 0], strict=False):
                cv2.line(out, tuple(map(int, a)), tuple(map(int, b)), colour, thickness, cv2.LINE_AA)
        else:
            closed = shape.type == PointsAnnotationType.LINE_LOOP
            cv2.polylines(out, [pts], closed, colour, thickness, cv2.LINE_AA)
    for circle in annotations.circles:
        radius = max(1, int(round(circle.diameter * scale / 2)))
        if circle.fill_color.a > 0:
            cv2.circle(out, px(circle.position), radius, _bgr(circle.fill_color), -1, cv2.LINE_AA)
        cv2.circle(out, px(circle.position), radius, _bgr(circle.outline_color), 1, cv2.LINE_AA)
    for text in annotations.texts:
        cv2.putText(
            out, text.text, px(text.position), cv2.FONT_HERSHEY_SIMPLEX, text.font_size / 30.0 * scale,
            _bgr(text.text_color), 1, cv2.LINE_AA,
        )
    return out


class OverlayParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    fps: float = Field(30.0, gt=0, description="frame rate that stamps the annotations (frame / fps)")


class FeatureOverlay(Node):
    """Faces, skin blobs and candidates of a frame as one ``foxglove.ImageAnnotations`` overlay."""

    name = "features.overlay"
    kind = Kind.PER_FRAME
    inputs = {
        "faces": Input(Faces, required=False),
        "blobs": Input(SkinBlobs, required=False),
        "candidates": Input(Candidates, required=False),
    }
    outputs = {"annotations": Output(ImageAnnotations)}
    Params: ClassVar[type[BaseModel]] = OverlayParams
    doc = "Overlay of the features and candidates, for Foxglove and `workbench features overlays`."

    def process(
        self, frame: int, faces: Faces | None = None, blobs: SkinBlobs | None = None,
        candidates: Candidates | None = None,
    ) -> dict[str, ImageAnnotations]:
        time_ns = int(round(frame * 1e9 / self.params.fps))
        return {"annotations": feature_annotations(time_ns, faces, blobs, candidates)}
