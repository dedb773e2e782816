"""2D and 3D poses in the design's joint vocabulary (``_l`` is the person's own left)."""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field

from workbench.messages import Message

JOINTS: tuple[str, ...] = (
    "head", "neck", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r",
    "pelvis", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r",
)
"""Every joint name a pose may carry, and no other."""

ARM_JOINTS: tuple[str, ...] = ("elbow_l", "elbow_r", "wrist_l", "wrist_r")
"""The joints paper 000 infers (its state nodes) and scores."""


class Joint2D(BaseModel):
    model_config = ConfigDict(extra="forbid")
    x: float
    y: float
    confidence: float = 1.0
    visible: bool = True


class Joint3D(BaseModel):
    model_config = ConfigDict(extra="forbid")
    x: float
    y: float
    z: float
    confidence: float = 1.0
    visible: bool = True


class Person2D(BaseModel):
    """One person's joints in pixels; a joint that was not found is absent."""

    model_config = ConfigDict(extra="forbid")
    id: int = 0
    joints: dict[str, Joint2D] = Field(default_factory=dict)


class Person3D(BaseModel):
    """One person's joints in metres, in the frame named by the message's ``frame_id``."""

    model_config = ConfigDict(extra="forbid")
    id: int = 0
    joints: dict[str, Joint3D] = Field(default_factory=dict)


class Pose2D(Message):
    """2D poses of the people in a frame (pixels, origin top-left, y down)."""

    type_name: ClassVar[str] = "motion.Pose2D"
    people: list[Person2D] = Field(default_factory=list)


class Pose3D(Message):
    """3D poses of the people in a frame; ``frame_id`` is ``camera`` (OpenCV axes) or ``world``."""

    type_name: ClassVar[str] = "motion.Pose3D"
    frame_id: str = "camera"
    people: list[Person3D] = Field(default_factory=list)


class ViewLabel(Message):
    """The view angle of the person to the camera: ``front``, ``left``, ``right`` or ``other``."""

    type_name: ClassVar[str] = "motion.ViewLabel"
    view: str
    azimuth_deg: float | None = None
