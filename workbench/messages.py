"""Message types: the contract between nodes.

A message type is a pydantic model with a stable ``type_name``, a JSON Schema, and an MCAP encoding.
Numpy arrays are allowed through :func:`ArrayOf`; they serialise to nested JSON lists and come back
with the declared dtype, so a recorded message read back equals the one written.

A type may be *recorded as* another (a decoded video frame is recorded as a
``foxglove.CompressedImage``): it then overrides :meth:`Message.to_record` and
:meth:`Message.from_record`, and the recording's channel carries the record type's schema.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, ClassVar, TypeVar

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, PlainSerializer, WithJsonSchema

M = TypeVar("M", bound="Message")


def ArrayOf(dtype: str, *, shape: str = "") -> Any:  # noqa: N802 - reads as a type in annotations
    """An ndarray field of a fixed dtype; ``shape`` documents the axes in the JSON Schema."""

    def coerce(value: Any) -> np.ndarray:
        return np.asarray(value, dtype=dtype)

    def to_json(array: np.ndarray) -> Any:
        return array.tolist()

    schema: dict[str, Any] = {"type": "array", "description": f"ndarray of {dtype}"}
    if shape:
        schema["description"] += f", shape {shape}"
    return Annotated[
        np.ndarray,
        BeforeValidator(coerce),
        PlainSerializer(to_json, when_used="json"),
        WithJsonSchema(schema),
    ]


class Message(BaseModel):
    """Base of every message type. ``frame`` is the index of the frame the message belongs to."""

    model_config = ConfigDict(
        arbitrary_types_allowed=True,
        extra="forbid",
        ser_json_bytes="base64",
        val_json_bytes="base64",
        ser_json_inf_nan="strings",
    )

    type_name: ClassVar[str] = "workbench.Message"
    frame: int = 0

    @classmethod
    def record_type(cls) -> type[Message]:
        """The message type written to a recording for this one (itself unless overridden)."""
        return cls

    def to_record(self, time_ns: int) -> Message:
        """The message to write to a recording; ``time_ns`` is the frame's timestamp."""
        return self

    @classmethod
    def from_record(cls: type[M], record: Message) -> M:
        """Rebuild this type from what :meth:`to_record` wrote."""
        if isinstance(record, cls):
            return record
        if type(record).type_name == cls.type_name:  # read back without the class at hand
            return cls.model_validate(record.model_dump())
        raise TypeError(f"cannot rebuild {cls.type_name} from {type(record).type_name}")

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        """The JSON Schema of this type, titled with its stable name."""
        schema = cls.model_json_schema(mode="serialization")
        schema["title"] = cls.type_name
        return schema

    def encode(self) -> bytes:
        return self.model_dump_json().encode()

    @classmethod
    def decode(cls: type[M], data: bytes) -> M:
        return cls.model_validate_json(data)

    def __eq__(self, other: object) -> bool:
        # Field-wise equality would compare ndarrays element-wise and fail on truthiness.
        if type(other) is not type(self):
            return NotImplemented
        assert isinstance(other, Message)
        same: bool = json.loads(self.encode()) == json.loads(other.encode())
        return same

    __hash__ = None  # type: ignore[assignment]


class Timing(Message):
    """Wall time one node spent on one frame; recorded on ``/<node_id>/_timing``."""

    type_name: ClassVar[str] = "workbench.Timing"
    node: str
    seconds: float
