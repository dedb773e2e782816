"""Foxglove's well-known schemas, so that a recording opens in Foxglove as it is.

Field names, types and JSON encodings follow Foxglove's published JSON Schemas (``foxglove.<Name>``,
``schemas/jsonschema/`` of foxglove/foxglove-sdk): times and durations are ``{sec, nsec}``, enums
are integers, ``bytes`` are *standard* base64 strings (``contentEncoding: base64``).

Two kinds of model live here:

- **Message types** — :class:`CompressedImage`, :class:`ImageAnnotations`, :class:`SceneUpdate`,
  :class:`FrameTransform` — are what a channel carries. They subclass :class:`~workbench.Message`
  and so carry ``frame``, the index of the frame they belong to.
- **Parts** — :class:`Color`, :class:`Point2`, :class:`Pose`, the annotations and primitives, … —
  are nested inside a message. They subclass :class:`FoxgloveModel`, not ``Message``: a frame index
  on every point of a polyline would be noise, and a part is never a channel's type.

How the frame index travels: Foxglove's schemas do not forbid additional properties (none sets
``additionalProperties: false``), so the extra top-level ``frame`` field validates against them and
Foxglove ignores it. The recorder also writes it as the MCAP message's ``sequence``, so a tool that
reads only Foxglove's fields still finds the frame. Our own schemas (``json_schema()``) stay strict
(``additionalProperties: false``) and list ``frame``.

``json_schema()`` of every type here is self-contained — nested types are inlined instead of
referenced through ``$defs`` — and each object is titled with its Foxglove name, which is the shape
Foxglove publishes and what its JSON decoder expects when it looks for base64 fields.
"""

from __future__ import annotations

import base64
import binascii
from enum import IntEnum
from typing import Annotated, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainSerializer,
    ValidationInfo,
    WithJsonSchema,
)

from workbench.messages import Message


def _bytes_from_json(value: Any, info: ValidationInfo) -> Any:
    # Foxglove writes standard base64 ('+', '/'); pydantic's own base64 mode is URL-safe, so
    # JSON strings are decoded here and only ever reach pydantic's bytes validator as bytes.
    if info.mode == "json" and isinstance(value, str):
        try:
            return base64.b64decode(value, validate=True)
        except binascii.Error as error:
            raise ValueError(f"not standard base64: {error}") from None
    return value


def _bytes_to_json(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


Base64Bytes = Annotated[
    bytes,
    BeforeValidator(_bytes_from_json),
    PlainSerializer(_bytes_to_json, return_type=str, when_used="json"),
    WithJsonSchema({"type": "string", "contentEncoding": "base64"}),
]
"""``bytes`` that JSON-encode as standard base64, as Foxglove's ``contentEncoding: base64`` fields."""


def _title_with_type_name(schema: dict[str, Any], model: type[Any]) -> None:
    schema["title"] = model.type_name


def _inline_refs(node: Any, definitions: dict[str, Any]) -> Any:
    """``node`` with every ``{"$ref": "#/$defs/X"}`` replaced by a copy of definition X.

    Foxglove's types are not recursive, so the expansion terminates.
    """
    if isinstance(node, dict):
        reference = node.get("$ref")
        if isinstance(reference, str) and reference.startswith("#/$defs/"):
            target = _inline_refs(definitions[reference.removeprefix("#/$defs/")], definitions)
            siblings = {k: _inline_refs(v, definitions) for k, v in node.items() if k != "$ref"}
            return {**target, **siblings}
        return {k: _inline_refs(v, definitions) for k, v in node.items() if k != "$defs"}
    if isinstance(node, list):
        return [_inline_refs(item, definitions) for item in node]
    return node


def _self_contained_schema(model: type[BaseModel], title: str) -> dict[str, Any]:
    schema = model.model_json_schema(mode="serialization")
    inlined: dict[str, Any] = _inline_refs(schema, schema.get("$defs", {}))
    inlined["title"] = title
    return inlined


class FoxgloveModel(BaseModel):
    """A part of a Foxglove message (a colour, a point, a primitive, …): no ``frame`` of its own."""

    model_config = ConfigDict(extra="forbid", json_schema_extra=_title_with_type_name)

    type_name: ClassVar[str] = "foxglove.Model"

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        """The self-contained JSON Schema of this part, titled with its Foxglove name."""
        return _self_contained_schema(cls, cls.type_name)


class _SelfContainedSchema:
    """Mixed into the Foxglove message types: ``json_schema()`` inlines the nested types.

    A mixin rather than a ``Message`` base class, so that the engine's registry, which collects
    every ``Message`` subclass of this module, sees only the four real message types.
    """

    type_name: ClassVar[str]

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        """The self-contained JSON Schema of this message, titled with its Foxglove name."""
        if not issubclass(cls, BaseModel):
            raise TypeError(f"{cls.__name__} mixes in a schema but is not a pydantic model")
        return _self_contained_schema(cls, cls.type_name)


# --- time -----------------------------------------------------------------------------------------

_NANOSECONDS = 1_000_000_000


class Time(FoxgloveModel):
    """A timestamp: seconds and nanoseconds since the epoch of the recording's clock."""

    type_name: ClassVar[str] = "time"
    sec: int = Field(ge=0)
    nsec: int = Field(ge=0, le=_NANOSECONDS - 1)

    @classmethod
    def from_ns(cls, time_ns: int) -> Time:
        """The time ``time_ns`` nanoseconds after the epoch."""
        return cls(sec=time_ns // _NANOSECONDS, nsec=time_ns % _NANOSECONDS)

    def to_ns(self) -> int:
        """This time in nanoseconds since the epoch."""
        return self.sec * _NANOSECONDS + self.nsec


class Duration(FoxgloveModel):
    """A signed span of time; ``nsec`` is always the non-negative remainder."""

    type_name: ClassVar[str] = "duration"
    sec: int
    nsec: int = Field(ge=0, le=_NANOSECONDS - 1)

    @classmethod
    def from_ns(cls, duration_ns: int) -> Duration:
        """A duration of ``duration_ns`` nanoseconds (negative allowed)."""
        return cls(sec=duration_ns // _NANOSECONDS, nsec=duration_ns % _NANOSECONDS)

    @classmethod
    def from_seconds(cls, seconds: float) -> Duration:
        """A duration of ``seconds``, rounded to the nanosecond."""
        return cls.from_ns(round(seconds * _NANOSECONDS))

    def to_ns(self) -> int:
        """This duration in nanoseconds."""
        return self.sec * _NANOSECONDS + self.nsec


# --- geometry and colour --------------------------------------------------------------------------


class Color(FoxgloveModel):
    """An RGBA colour, each channel in [0, 1]."""

    type_name: ClassVar[str] = "foxglove.Color"
    r: float
    g: float
    b: float
    a: float = 1.0

    @classmethod
    def rgba(cls, r: float, g: float, b: float, a: float = 1.0) -> Color:
        """A colour from its channels in [0, 1]."""
        return cls(r=r, g=g, b=b, a=a)

    @classmethod
    def hex(cls, code: str, a: float = 1.0) -> Color:
        """A colour from ``#rrggbb`` (the ``#`` is optional), e.g. ``Color.hex("#ff8800")``."""
        digits = code.removeprefix("#")
        if len(digits) != 6:
            raise ValueError(f"expected a colour as #rrggbb, got {code!r}")
        red, green, blue = (int(digits[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
        return cls(r=red, g=green, b=blue, a=a)


class Point2(FoxgloveModel):
    """A point in 2D image coordinates (pixels; origin at the top-left corner of the image)."""

    type_name: ClassVar[str] = "foxglove.Point2"
    x: float
    y: float

    @classmethod
    def xy(cls, x: float, y: float) -> Point2:
        """The point (x, y)."""
        return cls(x=x, y=y)

    @classmethod
    def from_rows(cls, points: ArrayLike) -> list[Point2]:
        """One point per row of an N×2 array."""
        rows = np.asarray(points, dtype=float).reshape(-1, 2)
        return [cls(x=x, y=y) for x, y in rows.tolist()]


class Point3(FoxgloveModel):
    """A point in 3D space."""

    type_name: ClassVar[str] = "foxglove.Point3"
    x: float
    y: float
    z: float

    @classmethod
    def xyz(cls, x: float, y: float, z: float) -> Point3:
        """The point (x, y, z)."""
        return cls(x=x, y=y, z=z)

    @classmethod
    def from_rows(cls, points: ArrayLike) -> list[Point3]:
        """One point per row of an N×3 array."""
        rows = np.asarray(points, dtype=float).reshape(-1, 3)
        return [cls(x=x, y=y, z=z) for x, y, z in rows.tolist()]


class Vector3(FoxgloveModel):
    """A vector (or position, or size) in 3D space."""

    type_name: ClassVar[str] = "foxglove.Vector3"
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0

    @classmethod
    def xyz(cls, x: float, y: float, z: float) -> Vector3:
        """The vector (x, y, z)."""
        return cls(x=x, y=y, z=z)


class Quaternion(FoxgloveModel):
    """An orientation as a unit quaternion; the default is the identity."""

    type_name: ClassVar[str] = "foxglove.Quaternion"
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0


class Pose(FoxgloveModel):
    """A position and orientation; the default is the origin with identity orientation."""

    type_name: ClassVar[str] = "foxglove.Pose"
    position: Vector3 = Field(default_factory=Vector3)
    orientation: Quaternion = Field(default_factory=Quaternion)

    @classmethod
    def at(cls, x: float, y: float, z: float) -> Pose:
        """The pose at (x, y, z) with identity orientation."""
        return cls(position=Vector3(x=x, y=y, z=z))


class KeyValuePair(FoxgloveModel):
    """A key with its value (user metadata on annotations and entities)."""

    type_name: ClassVar[str] = "foxglove.KeyValuePair"
    key: str
    value: str


# --- images ---------------------------------------------------------------------------------------


class CompressedImage(_SelfContainedSchema, Message):
    """A compressed image (``format`` is ``jpeg`` or ``png``; Foxglove also reads webp and avif)."""

    type_name: ClassVar[str] = "foxglove.CompressedImage"
    timestamp: Time
    frame_id: str = ""
    data: Base64Bytes
    format: str


class CircleAnnotation(FoxgloveModel):
    """A circle on an image, centred at ``position`` (pixels)."""

    type_name: ClassVar[str] = "foxglove.CircleAnnotation"
    timestamp: Time
    position: Point2
    diameter: float
    thickness: float = 1.0
    fill_color: Color = Field(default_factory=lambda: Color(r=0.0, g=0.0, b=0.0, a=0.0))
    outline_color: Color = Field(default_factory=lambda: Color(r=1.0, g=1.0, b=1.0))
    metadata: list[KeyValuePair] = Field(default_factory=list)


class PointsAnnotationType(IntEnum):
    """How a :class:`PointsAnnotation` joins its points."""

    UNKNOWN = 0
    POINTS = 1
    LINE_LOOP = 2
    LINE_STRIP = 3
    LINE_LIST = 4


class PointsAnnotation(FoxgloveModel):
    """Points on an image, drawn as dots or joined into lines according to ``type``."""

    type_name: ClassVar[str] = "foxglove.PointsAnnotation"
    timestamp: Time
    type: PointsAnnotationType
    points: list[Point2]
    outline_color: Color = Field(default_factory=lambda: Color(r=1.0, g=1.0, b=1.0))
    outline_colors: list[Color] = Field(default_factory=list)
    fill_color: Color = Field(default_factory=lambda: Color(r=0.0, g=0.0, b=0.0, a=0.0))
    thickness: float = 1.0
    metadata: list[KeyValuePair] = Field(default_factory=list)


class TextAnnotation(FoxgloveModel):
    """A text label on an image; ``position`` is its bottom-left corner (pixels)."""

    type_name: ClassVar[str] = "foxglove.TextAnnotation"
    timestamp: Time
    position: Point2
    text: str
    font_size: float = 12.0
    text_color: Color = Field(default_factory=lambda: Color(r=1.0, g=1.0, b=1.0))
    background_color: Color = Field(default_factory=lambda: Color(r=0.0, g=0.0, b=0.0, a=0.5))
    metadata: list[KeyValuePair] = Field(default_factory=list)


class ImageAnnotations(_SelfContainedSchema, Message):
    """Overlays for an image: circles, points/lines and text labels."""

    type_name: ClassVar[str] = "foxglove.ImageAnnotations"
    circles: list[CircleAnnotation] = Field(default_factory=list)
    points: list[PointsAnnotation] = Field(default_factory=list)
    texts: list[TextAnnotation] = Field(default_factory=list)


# --- 3D scenes ------------------------------------------------------------------------------------


class ArrowPrimitive(FoxgloveModel):
    """An arrow from the pose's position along its +x axis."""

    type_name: ClassVar[str] = "foxglove.ArrowPrimitive"
    pose: Pose = Field(default_factory=Pose)
    shaft_length: float
    shaft_diameter: float
    head_length: float
    head_diameter: float
    color: Color


class CubePrimitive(FoxgloveModel):
    """A box centred at the pose, ``size`` along each axis."""

    type_name: ClassVar[str] = "foxglove.CubePrimitive"
    pose: Pose = Field(default_factory=Pose)
    size: Vector3
    color: Color


class SpherePrimitive(FoxgloveModel):
    """A sphere or ellipsoid centred at the pose; ``size`` is its diameter along each axis."""

    type_name: ClassVar[str] = "foxglove.SpherePrimitive"
    pose: Pose = Field(default_factory=Pose)
    size: Vector3
    color: Color


class CylinderPrimitive(FoxgloveModel):
    """A cylinder or truncated cone along the pose's z axis, within a box of ``size``."""

    type_name: ClassVar[str] = "foxglove.CylinderPrimitive"
    pose: Pose = Field(default_factory=Pose)
    size: Vector3
    bottom_scale: float = 1.0
    top_scale: float = 1.0
    color: Color


class LineType(IntEnum):
    """How a :class:`LinePrimitive` joins its points."""

    LINE_STRIP = 0
    LINE_LOOP = 1
    LINE_LIST = 2


class LinePrimitive(FoxgloveModel):
    """Points joined by lines; ``indices`` (optional) index into ``points`` and ``colors``."""

    type_name: ClassVar[str] = "foxglove.LinePrimitive"
    type: LineType = LineType.LINE_STRIP
    pose: Pose = Field(default_factory=Pose)
    thickness: float
    scale_invariant: bool = False
    points: list[Point3]
    color: Color = Field(default_factory=lambda: Color(r=1.0, g=1.0, b=1.0))
    colors: list[Color] = Field(default_factory=list)
    indices: list[Annotated[int, Field(ge=0)]] = Field(default_factory=list)


class TriangleListPrimitive(FoxgloveModel):
    """Triangles from consecutive triples of ``points`` (or of ``indices``)."""

    type_name: ClassVar[str] = "foxglove.TriangleListPrimitive"
    pose: Pose = Field(default_factory=Pose)
    points: list[Point3]
    color: Color = Field(default_factory=lambda: Color(r=1.0, g=1.0, b=1.0))
    colors: list[Color] = Field(default_factory=list)
    indices: list[Annotated[int, Field(ge=0)]] = Field(default_factory=list)


class TextPrimitive(FoxgloveModel):
    """A text label in the scene, centred at the pose."""

    type_name: ClassVar[str] = "foxglove.TextPrimitive"
    pose: Pose = Field(default_factory=Pose)
    billboard: bool = True
    font_size: float = 12.0
    scale_invariant: bool = True
    color: Color = Field(default_factory=lambda: Color(r=1.0, g=1.0, b=1.0))
    text: str


class ModelPrimitive(FoxgloveModel):
    """A 3D model from ``url`` or embedded ``data`` (``media_type`` says which format)."""

    type_name: ClassVar[str] = "foxglove.ModelPrimitive"
    pose: Pose = Field(default_factory=Pose)
    scale: Vector3 = Field(default_factory=lambda: Vector3(x=1.0, y=1.0, z=1.0))
    color: Color = Field(default_factory=lambda: Color(r=1.0, g=1.0, b=1.0))
    override_color: bool = False
    url: str = ""
    media_type: str = ""
    data: Base64Bytes = b""


class SceneEntity(FoxgloveModel):
    """A visual element of a 3D scene, made of primitives sharing one frame of reference.

    An entity replaces any earlier entity with the same ``id`` on the same topic; a zero
    ``lifetime`` keeps it until it is replaced or deleted.
    """

    type_name: ClassVar[str] = "foxglove.SceneEntity"
    timestamp: Time
    frame_id: str
    id: str
    lifetime: Duration = Field(default_factory=lambda: Duration(sec=0, nsec=0))
    frame_locked: bool = False
    metadata: list[KeyValuePair] = Field(default_factory=list)
    arrows: list[ArrowPrimitive] = Field(default_factory=list)
    cubes: list[CubePrimitive] = Field(default_factory=list)
    spheres: list[SpherePrimitive] = Field(default_factory=list)
    cylinders: list[CylinderPrimitive] = Field(default_factory=list)
    lines: list[LinePrimitive] = Field(default_factory=list)
    triangles: list[TriangleListPrimitive] = Field(default_factory=list)
    texts: list[TextPrimitive] = Field(default_factory=list)
    models: list[ModelPrimitive] = Field(default_factory=list)


class SceneEntityDeletionType(IntEnum):
    """Which entities a :class:`SceneEntityDeletion` removes."""

    MATCHING_ID = 0
    ALL = 1


class SceneEntityDeletion(FoxgloveModel):
    """Removes earlier entities on the same topic: the one with ``id``, or all of them."""

    type_name: ClassVar[str] = "foxglove.SceneEntityDeletion"
    timestamp: Time
    type: SceneEntityDeletionType
    id: str = ""


class SceneUpdate(_SelfContainedSchema, Message):
    """An update to a 3D scene: deletions first, then entities to add or replace."""

    type_name: ClassVar[str] = "foxglove.SceneUpdate"
    deletions: list[SceneEntityDeletion] = Field(default_factory=list)
    entities: list[SceneEntity] = Field(default_factory=list)


class FrameTransform(_SelfContainedSchema, Message):
    """Where ``child_frame_id`` sits in ``parent_frame_id``: translation first, then rotation."""

    type_name: ClassVar[str] = "foxglove.FrameTransform"
    timestamp: Time
    parent_frame_id: str
    child_frame_id: str
    translation: Vector3 = Field(default_factory=Vector3)
    rotation: Quaternion = Field(default_factory=Quaternion)

