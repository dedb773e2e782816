"""A hidden Markov model over action labels: temporal filtering of per-frame predictions.

Paper 001 labels every frame independently and names "temporally filtering the predictions" as the
next step ("some jumps in the graphs can presumably be eliminated by applying an online filter").
Here the hidden state is the person's true action; it persists from frame to frame with a sticky
transition matrix, and the classifier's label is a noisy observation of it, with a confusion model
whose sharpness grows with the classifier's score.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.action.labels import LabelTrack, label_codes
from plugins.messages import Action, PersonAction
from workbench import Input, Kind, Node, Output, Window


def sticky_transition_matrix(n_labels: int, stay: float) -> np.ndarray:
    """Transition matrix keeping the label with probability ``stay``, else moving uniformly.

    Parameters
    ----------
    n_labels : int
        Number of hidden states K.
    stay : float
        Self-transition probability, in (0, 1].

    Returns
    -------
    ndarray, shape (K, K)
        Row-stochastic ``A[i, j] = P(s_t = j | s_{t-1} = i)``.

    Examples
    --------
    >>> sticky_transition_matrix(3, 0.8).round(2).tolist()
    [[0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.8]]
    """
    if n_labels == 1:
        return np.ones((1, 1))
    move = (1.0 - stay) / (n_labels - 1)
    return np.full((n_labels, n_labels), move) + np.eye(n_labels) * (stay - move)


def label_emissions(
    observed: np.ndarray, scores: np.ndarray, n_labels: int, accuracy: float
) -> np.ndarray:
    """Per-frame likelihoods ``P(observation_t | s_t = k)`` under a symmetric confusion model.

    A classifier of accuracy ``a`` reports the true label with probability ``a`` and each other
    label with ``(1 - a) / (K - 1)``. A per-frame score ``c`` in [0, 1] interpolates between that
    model (``c = 1``) and an uninformative observation (``c = 0``): the effective accuracy is
    ``a·c + (1 - c) / K``.

    Parameters
    ----------
    observed : ndarray of int, shape (T,)
        Observed label codes in ``[0, K)``; ``-1`` where no label was observed (likelihood 1).
    scores : ndarray of float, shape (T,)
        Classifier scores, clipped to [0, 1].
    n_labels : int
        Number of labels K.
    accuracy : float
        Accuracy ``a`` of a full-score observation (paper 001 reports about 0.8).

    Returns
    -------
    ndarray, shape (T, K)
    """
    observed = np.asarray(observed, dtype=np.int64)
    scores = np.clip(np.asarray(scores, dtype=np.float64), 0.0, 1.0)
    if n_labels == 1:
        return np.ones((len(observed), 1))
    hit = accuracy * scores + (1.0 - scores) / n_labels
    miss = (1.0 - hit) / (n_labels - 1)
    likelihood = np.repeat(miss[:, None], n_labels, axis=1)
    seen = observed >= 0
    likelihood[np.flatnonzero(seen), observed[seen]] = hit[seen]
    likelihood[~seen] = 1.0
    return likelihood


def forward_filter(
    emissions: np.ndarray, transition: np.ndarray, prior: np.ndarray | None = None
) -> np.ndarray:
    """Filtered posteriors ``P(s_t | o_1..o_t)`` by the normalised forward recursion.

    ``alpha_t ∝ e_t ⊙ (Aᵀ alpha_{t-1})`` with ``alpha_0 ∝ e_0 ⊙ prior`` (Rabiner 1989, Eq. 19-20,
    with per-step normalisation).

    Parameters
    ----------
    emissions : ndarray, shape (T, K)
    transition : ndarray, shape (K, K)
    prior : ndarray, shape (K,), optional
        Initial state distribution; uniform when omitted.

    Returns
    -------
    ndarray, shape (T, K)
        Each row sums to 1.
    """
    n_frames, n_labels = emissions.shape
    belief = np.full(n_labels, 1.0 / n_labels) if prior is None else np.asarray(prior, float)
    filtered = np.empty((n_frames, n_labels))
    for t in range(n_frames):
        predicted = belief if t == 0 else transition.T @ belief
        belief = predicted * emissions[t]
        belief /= belief.sum()
        filtered[t] = belief
    return filtered


def forward_backward(
    emissions: np.ndarray, transition: np.ndarray, prior: np.ndarray | None = None
) -> np.ndarray:
    """Smoothed posteriors ``P(s_t | o_1..o_T)`` (Rabiner 1989, Eq. 27, normalised recursions)."""
    n_frames, n_labels = emissions.shape
    filtered = forward_filter(emissions, transition, prior)
    smoothed = np.empty_like(filtered)
    beta = np.ones(n_labels)
    for t in range(n_frames - 1, -1, -1):
        posterior = filtered[t] * beta
        smoothed[t] = posterior / posterior.sum()
        beta = transition @ (emissions[t] * beta)
        beta /= beta.sum()
    return smoothed


def viterbi(
    emissions: np.ndarray, transition: np.ndarray, prior: np.ndarray | None = None
) -> np.ndarray:
    """Most probable state sequence ``argmax P(s_1..s_T | o_1..o_T)`` (Viterbi 1967), in log space.

    Returns
    -------
    ndarray of int, shape (T,)
    """
    n_frames, n_labels = emissions.shape
    with np.errstate(divide="ignore"):
        log_a = np.log(transition)
        log_e = np.log(emissions)
        log_prior = np.full(n_labels, -np.log(n_labels)) if prior is None else np.log(prior)
    score = log_prior + log_e[0]
    back = np.zeros((n_frames, n_labels), dtype=np.int64)
    for t in range(1, n_frames):
        candidates = score[:, None] + log_a
        back[t] = np.argmax(candidates, axis=0)
        score = candidates[back[t], np.arange(n_labels)] + log_e[t]
    path = np.empty(n_frames, dtype=np.int64)
    path[-1] = int(np.argmax(score))
    for t in range(n_frames - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path


class HMMParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    labels: list[str] = Field(
        default_factory=lambda: ["stand", "walk", "walk_run", "run"],
        description="The label set; unlisted labels seen in the input join it as they appear.",
    )
    stay: float = Field(0.98, gt=0.0, le=1.0, description="Self-transition probability per frame.")
    accuracy: float = Field(
        0.8, gt=0.0, le=1.0, description="Classifier accuracy at score 1 (paper 001: ~80%)."
    )


class ActionHMM(Node):
    """Online forward filtering: each frame's label is the filtered posterior's mode."""

    name = "action.hmm"
    kind = Kind.STREAM
    inputs = {"action": Input(Action, doc="per-frame labels per person, e.g. from the ragdoll")}
    outputs = {"action": Output(Action, doc="filtered labels; score = posterior of the label")}
    doc = "Sticky-transition HMM per person id, forward-filtered online (causal)."

    class Params(HMMParams):
        forget_after: int = Field(
            250,
            ge=1,
            description="Frames without a label after which a person's filter is dropped.",
        )

    def __init__(self, params, context):  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        self.labels = LabelTrack(params.labels)
        self.beliefs: dict[int, np.ndarray] = {}
        self.last_seen: dict[int, int] = {}

    def process(self, frame: int, action: Action) -> dict[str, Action]:
        people = []
        for person in action.people:
            code = self.labels.code(person.label)
            n_labels = len(self.labels)
            transition = sticky_transition_matrix(n_labels, self.params.stay)
            emission = label_emissions(
                np.array([code]), np.array([person.score]), n_labels, self.params.accuracy
            )[0]
            belief = self.beliefs.get(person.id)
            if belief is None:
                belief = np.full(n_labels, 1.0 / n_labels)
            else:
                # A label first seen now enters with zero mass; the transition gives it its share.
                belief = np.pad(belief, (0, n_labels - len(belief)))
                gap = frame - self.last_seen[person.id]
                belief = np.linalg.matrix_power(transition.T, max(gap, 1)) @ belief
            belief = belief * emission
            belief /= belief.sum()
            self.beliefs[person.id] = belief
            self.last_seen[person.id] = frame
            best = int(np.argmax(belief))
            people.append(
                PersonAction(id=person.id, label=self.labels.names[best], score=float(belief[best]))
            )
        for person_id in [
            p for p, seen in self.last_seen.items() if frame - seen > self.params.forget_after
        ]:
            del self.beliefs[person_id], self.last_seen[person_id]
        return {"action": Action(people=people)}


class ActionHMMWindow(Node):
    """Offline (centred window) or fixed-lag (trailing window) HMM decoding per person."""

    name = "action.hmm_window"
    kind = Kind.WINDOWED
    inputs = {"action": Input(Action, doc="per-frame labels per person")}
    outputs = {
        "action": Output(Action, doc="decoded labels; score = smoothed posterior of the label")
    }
    doc = "Sticky-transition HMM per person id, Viterbi-decoded over a sliding window of frames."

    class Params(HMMParams):
        size: int = Field(25, ge=1, description="Window length in frames.")
        align: Literal["centre", "trailing"] = "centre"
        decoder: Literal["viterbi", "posterior"] = Field(
            "viterbi", description="Viterbi path, or the mode of the forward-backward marginal."
        )

    def window(self) -> Window:
        return Window(self.params.size, self.params.align)

    def process(self, frame: int, action: list[Action]) -> dict[str, Action]:
        at = next(i for i, message in enumerate(action) if message.frame == frame)
        labels = LabelTrack(self.params.labels)
        people = []
        for person in action[at].people:
            codes, scores = label_codes(action, person.id, labels)
            n_labels = len(labels)
            transition = sticky_transition_matrix(n_labels, self.params.stay)
            emissions = label_emissions(codes, scores, n_labels, self.params.accuracy)
            posterior = forward_backward(emissions, transition)
            if self.params.decoder == "viterbi":
                best = int(viterbi(emissions, transition)[at])
            else:
                best = int(np.argmax(posterior[at]))
            people.append(
                PersonAction(
                    id=person.id, label=labels.names[best], score=float(posterior[at, best])
                )
            )
        return {"action": Action(people=people)}
