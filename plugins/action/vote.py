"""Sliding majority vote over each person's per-frame action labels."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.action.labels import LabelTrack, label_codes
from plugins.messages import Action, PersonAction
from workbench import Input, Kind, Node, Output, Window


def sliding_majority_vote(
    codes: np.ndarray,
    size: int,
    align: Literal["centre", "trailing"] = "centre",
    weights: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Majority label in a sliding window around every frame (a mode filter on label sequences).

    The window at frame ``t`` covers ``[t - before, t + after]`` clipped to the sequence, with
    ``before = size // 2`` when centred and ``size - 1`` when trailing (a causal filter with a lag
    of about half the window). A label change is kept once the new label fills more than half a
    window, so a true change appears with a lag of at most ``size // 2 + 1`` frames when trailing
    and none when centred; runs shorter than half a window are voted away. Ties go to the frame's
    own label when it is among the tied, otherwise to the lowest code.

    Parameters
    ----------
    codes : ndarray of int, shape (T,)
        Label codes in ``[0, K)``; ``-1`` where the frame has no label (it casts no vote).
    size : int
        Window length in frames.
    align : {"centre", "trailing"}
    weights : ndarray, shape (T,), optional
        Vote weight per frame (e.g. the classifier's score); 1 when omitted.

    Returns
    -------
    labels : ndarray of int, shape (T,)
        The winning code per frame (``-1`` where the window holds no vote).
    share : ndarray of float, shape (T,)
        The winner's share of the window's votes.

    Examples
    --------
    >>> sliding_majority_vote(np.array([0, 0, 1, 0, 0]), 3)[0].tolist()
    [0, 0, 0, 0, 0]
    """
    codes = np.asarray(codes, dtype=np.int64)
    n_frames = len(codes)
    n_labels = int(codes.max()) + 1 if n_frames and codes.max() >= 0 else 0
    if n_labels == 0:
        return np.full(n_frames, -1, dtype=np.int64), np.zeros(n_frames)
    weight = np.ones(n_frames) if weights is None else np.asarray(weights, dtype=np.float64)
    votes = np.zeros((n_frames + 1, n_labels))
    seen = codes >= 0
    votes[1:][np.flatnonzero(seen), codes[seen]] = weight[seen]
    cumulative = np.cumsum(votes, axis=0)
    before = size // 2 if align == "centre" else size - 1
    after = size - 1 - before
    t = np.arange(n_frames)
    start = np.clip(t - before, 0, n_frames)
    stop = np.clip(t + after + 1, 0, n_frames)
    counts = cumulative[stop] - cumulative[start]
    best = counts.max(axis=1)
    # Tie-break: the frame's own label wins a tie; among others, the lowest code.
    own = np.zeros_like(counts, dtype=bool)
    own[np.flatnonzero(seen), codes[seen]] = True
    tied = np.isclose(counts, best[:, None]) & (best[:, None] > 0)
    winner = np.where(
        (tied & own).any(axis=1), np.argmax(tied & own, axis=1), np.argmax(tied, axis=1)
    )
    total = counts.sum(axis=1)
    share = np.divide(best, total, out=np.zeros(n_frames), where=total > 0)
    return np.where(total > 0, winner, -1), share


class ActionVote(Node):
    """Sliding majority vote per person id over a window of frames."""

    name = "action.vote"
    kind = Kind.WINDOWED
    inputs = {"action": Input(Action, doc="per-frame labels per person")}
    outputs = {
        "action": Output(Action, doc="voted labels; score = the winner's share of the votes")
    }
    doc = (
        "Majority label per person id in a sliding window (centred, or trailing for online use), "
        "each label voting with its score."
    )

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        size: int = Field(15, ge=1, description="Window length in frames.")
        align: Literal["centre", "trailing"] = "centre"
        weight_by_score: bool = Field(True, description="Weigh each frame's vote by its score (its confidence).")

    def window(self) -> Window:
        return Window(self.params.size, self.params.align)

    def process(self, frame: int, action: list[Action]) -> dict[str, Action]:
        at = next(i for i, message in enumerate(action) if message.frame == frame)
        people = []
        for person in action[at].people:
            labels = LabelTrack()
            codes, scores = label_codes(action, person.id, labels)
            winner, share = sliding_majority_vote(
                codes,
                self.params.size,
                self.params.align,
                scores if self.params.weight_by_score else None,
            )
            people.append(
                PersonAction(id=person.id, label=labels.names[winner[at]], score=float(share[at]))
            )
        return {"action": Action(people=people)}
