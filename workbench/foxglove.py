"""Foxglove's well-known schemas, so that a recording opens in Foxglove as it is.

Field names and types follow Foxglove's published JSON Schemas (``foxglove.<Name>``); in JSON
encoding ``bytes`` are base64 strings and times are ``{sec, nsec}``.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict

from workbench.messages import Message


class Time(BaseModel):
    model_config = ConfigDict(extra="forbid")
    sec: int
    nsec: int

    @classmethod
    def from_ns(cls, time_ns: int) -> Time:
        return cls(sec=time_ns // 1_000_000_000, nsec=time_ns % 1_000_000_000)


class CompressedImage(Message):
    """A compressed image (``format`` is ``jpeg`` or ``png``)."""

    type_name: ClassVar[str] = "foxglove.CompressedImage"
    timestamp: Time
    frame_id: str = ""
    data: bytes
    format: str
