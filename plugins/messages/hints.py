"""Body-part hints: labelled 2D points with a reliability each (paper 001's image module output).

A part may appear several times or not at all; names are the joint names plus ``torso``, ``hand_l``,
``hand_r``, ``foot_l`` and ``foot_r``.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field

from workbench.messages import Message


class BodyPart(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str
    x: float
    y: float
    reliability: float = 1.0


class PersonHints(BaseModel):
    """The hints of one tracked person (a hypothesis, in the paper's words)."""

    model_config = ConfigDict(extra="forbid")
    id: int
    parts: list[BodyPart] = Field(default_factory=list)
    box: tuple[float, float, float, float] | None = None  # x, y, w, h of the person in pixels


class BodyPartHints(Message):
    type_name: ClassVar[str] = "motion.BodyPartHints"
    people: list[PersonHints] = Field(default_factory=list)
