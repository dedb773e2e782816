"""Candidate positions of each joint: the states of the Markov network's nodes."""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field

from workbench.messages import ArrayOf, Message

HAND_SCORE = 1.0
"""A wrist candidate scored above this is a skin-blob hand (scored 1 + the blob's skin
likelihood); a wrist found by motion alone scores at most this."""


class JointCandidates(BaseModel):
    """K candidate pixel positions of one joint with a feature score each (higher is better; a
    wrist candidate scored above 1 is a skin-blob hand)."""

    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True)
    points: ArrayOf("float32", shape="K×2 (x, y) pixels")  # type: ignore[valid-type]
    scores: ArrayOf("float32", shape="K")  # type: ignore[valid-type]


class Candidates(Message):
    """Per joint, its candidates; ``strategy`` names how they were made (``detected``, ``uniform``)."""

    type_name: ClassVar[str] = "motion.Candidates"
    strategy: str
    joints: dict[str, JointCandidates] = Field(default_factory=dict)
