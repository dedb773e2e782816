"""Action labels per person per frame."""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field

from workbench.messages import Message


class PersonAction(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: int = 0
    label: str
    score: float = 1.0


class Action(Message):
    """The action each person performs in this frame (label set: the motion database's)."""

    type_name: ClassVar[str] = "motion.Action"
    people: list[PersonAction] = Field(default_factory=list)
