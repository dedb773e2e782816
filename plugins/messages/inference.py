"""What the Markov-network inference says beyond the pose: beliefs over candidates, per joint."""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field

from workbench.messages import ArrayOf, Message


class JointBelief(BaseModel):
    """A state node's belief: its K candidate positions, the normalised belief of each, and the
    index of the chosen one (``-1`` when none was chosen)."""

    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True)
    points: ArrayOf("float32", shape="K×2 (x, y) pixels")  # type: ignore[valid-type]
    belief: ArrayOf("float32", shape="K, sums to 1")  # type: ignore[valid-type]
    chosen: int = -1


class Beliefs(Message):
    """Beliefs of the arm joints of one frame under the winning view's priors.

    ``view_scores`` is each view's log posterior of its best configuration (the winner's is the
    highest); ``iterations`` and ``converged`` report the belief propagation that produced them.
    An empty ``joints`` means no inference could be made for the frame.
    """

    type_name: ClassVar[str] = "motion.Beliefs"
    view: str = ""
    view_scores: dict[str, float] = Field(default_factory=dict)
    joints: dict[str, JointBelief] = Field(default_factory=dict)
    iterations: int = 0
    converged: bool = True


class BeliefHistory(Message):
    """How the beliefs of the frame's state nodes evolved over BP iterations (Gao & Shi, Fig. 7(c)):
    per joint an ``(iterations + 1) × K`` array, row 0 before the first iteration."""

    type_name: ClassVar[str] = "motion.BeliefHistory"
    view: str = ""
    joints: dict[str, ArrayOf("float32", shape="(iterations+1)×K")] = Field(  # type: ignore[valid-type]
        default_factory=dict
    )
