"""Our Foxglove models against Foxglove's published JSON Schemas (shipped in schemas/foxglove/)."""

from __future__ import annotations

import base64
import functools
import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from pydantic import BaseModel

from workbench import foxglove as fx
from workbench.plugins import _engine_message_types

SCHEMAS = Path(__file__).resolve().parents[2] / "schemas" / "foxglove"

T = fx.Time(sec=12, nsec=345)
RED = fx.Color.rgba(1.0, 0.0, 0.0)
POSE = fx.Pose.at(1.0, 2.0, 3.0)


@functools.cache
def foxglove_schema(name: str) -> dict[str, Any]:
    schema: dict[str, Any] = json.loads((SCHEMAS / f"{name}.json").read_text())
    return schema


@functools.cache
def foxglove_validator(name: str) -> jsonschema.Draft202012Validator:
    """A validator for Foxglove's schema ``name``, the schema itself checked once."""
    schema = foxglove_schema(name)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def as_json(model: BaseModel) -> Any:
    return json.loads(model.model_dump_json())


EXAMPLES: list[BaseModel] = [
    RED,
    fx.Point2.xy(3.5, 4.0),
    fx.Point3.xyz(1.0, 2.0, 3.0),
    fx.Vector3.xyz(0.5, 0.25, 2.0),
    fx.Quaternion(x=0.0, y=0.0, z=0.7071, w=0.7071),
    POSE,
    fx.KeyValuePair(key="joint", value="wrist_l"),
    fx.CompressedImage(frame=7, timestamp=T, frame_id="camera", data=b"\xff\xd8\xfb\xff", format="jpeg"),
    fx.CircleAnnotation(timestamp=T, position=fx.Point2.xy(10, 20), diameter=6.0, outline_color=RED),
    fx.PointsAnnotation(
        timestamp=T, type=fx.PointsAnnotationType.LINE_STRIP,
        points=fx.Point2.from_rows([[0, 0], [5, 5], [9, 1]]), outline_colors=[RED, RED, RED],
    ),
    fx.TextAnnotation(timestamp=T, position=fx.Point2.xy(1, 2), text="elbow_r", font_size=14.0),
    fx.ImageAnnotations(
        frame=3,
        circles=[fx.CircleAnnotation(timestamp=T, position=fx.Point2.xy(1, 1), diameter=2.0)],
        points=[fx.PointsAnnotation(timestamp=T, type=fx.PointsAnnotationType.POINTS,
                                    points=[fx.Point2.xy(4, 4)])],
        texts=[fx.TextAnnotation(timestamp=T, position=fx.Point2.xy(0, 9), text="head")],
    ),
    fx.ArrowPrimitive(pose=POSE, shaft_length=1.0, shaft_diameter=0.1, head_length=0.3,
                      head_diameter=0.2, color=RED),
    fx.CubePrimitive(pose=POSE, size=fx.Vector3.xyz(1, 1, 1), color=RED),
    fx.SpherePrimitive(size=fx.Vector3.xyz(0.1, 0.1, 0.1), color=fx.Color.hex("#00ff88")),
    fx.CylinderPrimitive(size=fx.Vector3.xyz(0.2, 0.2, 1.0), top_scale=0.5, color=RED),
    fx.LinePrimitive(type=fx.LineType.LINE_LIST, thickness=0.02,
                     points=fx.Point3.from_rows([[0, 0, 0], [0, 0, 1]]), indices=[0, 1]),
    fx.TriangleListPrimitive(points=fx.Point3.from_rows([[0, 0, 0], [1, 0, 0], [0, 1, 0]])),
    fx.TextPrimitive(pose=POSE, text="pelvis"),
    fx.ModelPrimitive(url="package://humanoid.glb", media_type="model/gltf-binary", data=b"\x00\xfe"),
    fx.SceneEntity(
        timestamp=T, frame_id="world", id="person-0", lifetime=fx.Duration.from_seconds(0.5),
        spheres=[fx.SpherePrimitive(pose=POSE, size=fx.Vector3.xyz(0.1, 0.1, 0.1), color=RED)],
        lines=[fx.LinePrimitive(thickness=0.02, points=fx.Point3.from_rows([[0, 0, 0], [1, 1, 1]]))],
        metadata=[fx.KeyValuePair(key="view", value="frontal")],
    ),
    fx.SceneEntityDeletion(timestamp=T, type=fx.SceneEntityDeletionType.ALL),
    fx.SceneUpdate(
        frame=11,
        deletions=[fx.SceneEntityDeletion(timestamp=T, type=fx.SceneEntityDeletionType.MATCHING_ID,
                                          id="person-1")],
        entities=[fx.SceneEntity(timestamp=T, frame_id="world", id="person-0",
                                 texts=[fx.TextPrimitive(text="walk")])],
    ),
    fx.FrameTransform(timestamp=T, parent_frame_id="world", child_frame_id="camera",
                      translation=fx.Vector3.xyz(0, 0, 2)),
]


def foxglove_name(model: BaseModel) -> str:
    name: str = type(model).type_name  # type: ignore[attr-defined]
    return name.removeprefix("foxglove.")


@pytest.mark.parametrize("model", EXAMPLES, ids=foxglove_name)
def test_instances_validate_against_foxglove_schema(model: BaseModel) -> None:
    foxglove_validator(foxglove_name(model)).validate(as_json(model))


@pytest.mark.parametrize("model", EXAMPLES, ids=foxglove_name)
def test_own_schema_is_titled_with_foxglove_name_and_accepts_instance(model: BaseModel) -> None:
    own = type(model).json_schema()  # type: ignore[attr-defined]
    assert own["title"] == foxglove_schema(foxglove_name(model))["title"]
    assert "$defs" not in own and "$ref" not in json.dumps(own)  # self-contained, as Foxglove's
    jsonschema.Draft202012Validator(own).validate(as_json(model))


@pytest.mark.parametrize("model", EXAMPLES, ids=foxglove_name)
def test_json_round_trip_is_exact(model: BaseModel) -> None:
    assert type(model).model_validate_json(model.model_dump_json()) == model


@pytest.mark.parametrize("model", EXAMPLES, ids=foxglove_name)
def test_field_names_are_foxglove_names(model: BaseModel) -> None:
    foxglove_fields = set(foxglove_schema(foxglove_name(model))["properties"])
    ours = set(as_json(model)) - {"frame"}
    assert ours == foxglove_fields


def test_nested_titles_are_foxglove_names() -> None:
    schema = fx.SceneUpdate.json_schema()
    entity = schema["properties"]["entities"]["items"]
    assert entity["title"] == "foxglove.SceneEntity"
    assert entity["properties"]["lines"]["items"]["title"] == "foxglove.LinePrimitive"
    assert entity["properties"]["lifetime"]["title"] == "duration"


def test_bytes_are_standard_base64_with_content_encoding() -> None:
    payload = bytes([0xFB, 0xFF, 0xBF, 0x00])  # encodes with '+' and '/' in standard base64
    image = fx.CompressedImage(timestamp=T, data=payload, format="png")
    encoded = as_json(image)["data"]
    assert encoded == base64.b64encode(payload).decode()
    assert "+" in encoded and "/" in encoded
    assert fx.CompressedImage.json_schema()["properties"]["data"]["contentEncoding"] == "base64"
    with pytest.raises(ValueError, match="base64"):
        fx.CompressedImage.model_validate_json(json.dumps({**as_json(image), "data": "-__-"}))


def test_frame_index_is_an_extra_property_that_foxglove_schemas_allow() -> None:
    for path in SCHEMAS.glob("*.json"):
        assert json.loads(path.read_text()).get("additionalProperties", True) is not False, path
    update = as_json(fx.SceneUpdate(frame=42))
    assert update["frame"] == 42
    foxglove_validator("SceneUpdate").validate(update)


def test_only_channel_level_types_are_messages() -> None:
    names = {t.type_name for t in _engine_message_types()}
    assert {"foxglove.CompressedImage", "foxglove.ImageAnnotations", "foxglove.SceneUpdate",
            "foxglove.FrameTransform"} <= names
    assert not any(name in names for name in ("foxglove.Color", "foxglove.Point2", "foxglove.Pose"))
    assert "frame" not in as_json(RED)


def test_helpers() -> None:
    assert fx.Color.hex("ff8000", a=0.5) == fx.Color(r=1.0, g=128 / 255, b=0.0, a=0.5)
    with pytest.raises(ValueError, match="#rrggbb"):
        fx.Color.hex("#fff")
    assert fx.Time.from_ns(3_000_000_007) == fx.Time(sec=3, nsec=7)
    assert fx.Time.from_ns(3_000_000_007).to_ns() == 3_000_000_007
    assert fx.Duration.from_ns(-1) == fx.Duration(sec=-1, nsec=999_999_999)
    assert fx.Duration.from_seconds(-1.5).to_ns() == -1_500_000_000
    assert fx.Point3.from_rows([[1, 2, 3], [4, 5, 6]])[1] == fx.Point3(x=4, y=5, z=6)
    assert fx.Pose().orientation == fx.Quaternion(x=0, y=0, z=0, w=1)
    with pytest.raises(ValueError):
        fx.Time(sec=0, nsec=1_000_000_000)


def test_times_and_durations_validate_against_foxglove_schemas() -> None:
    lifetime = fx.Duration.from_seconds(-0.25)
    foxglove_validator("Duration").validate(as_json(lifetime))
    embedded = foxglove_schema("SceneEntity")["properties"]
    jsonschema.Draft202012Validator(embedded["lifetime"]).validate(as_json(lifetime))
    timestamp = as_json(fx.Time.from_ns(1_700_000_000_123_456_789))
    jsonschema.Draft202012Validator(embedded["timestamp"]).validate(timestamp)
