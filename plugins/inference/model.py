"""The upper-body Markov network of Gao & Shi: single frames, windows of frames, and view selection.

State nodes, per frame, are the four arm joints ``elbow_l, elbow_r, wrist_l, wrist_r`` (their
candidates are the states); the shoulders are observed, from the shoulder-girdle estimate. Per side,

- the upper arm (shoulder → elbow) gives the elbow its evidence ``P(x|s)`` (Eq. 5) and, the shoulder
  being fixed, turns the prior ``P_se(s_shoulder, s_elbow)`` into an elbow term;
- the lower arm (elbow → wrist) joins elbow and wrist by ``P(x|s) · P_ew(s_elbow, s_wrist)``;
- Eq. (8) divides by ``P(s_i)^(deg(i)−1)``: the elbow, with two spatial neighbours, by ``P(s_elbow)``.

A frame alone is a forest (two chains) and BP on it is exact. A window links the same joint in
consecutive frames by ``exp(−|s^t − s^{t+1}|² / (2σ²))`` (Eq. 12), which makes a ladder per side and
the graph loopy. Beliefs are computed for each view's priors; the view and configuration with the
highest posterior win (§3.2).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Literal

import numpy as np

from plugins.inference.bp import (
    BeliefPropagationResult,
    PairwiseMarkovNetwork,
    ScaledTable,
    belief_propagation,
    belief_propagation_many,
    map_configuration,
    scaled_table,
)
from plugins.inference.limb_evidence import (
    Limb,
    MotionPixelSums,
    limb_counts,
    log_limb_likelihood,
    twice_band_contrast,
)
from plugins.inference.priors import ArmPriors, PersonFrame, PriorGrid

STATE_JOINTS: tuple[str, ...] = ("elbow_l", "elbow_r", "wrist_l", "wrist_r")
"""The state nodes of one frame, in node order."""

LOOPY_TABLE_DTYPE = np.float32
"""Precision of the window's sum-product products (bp.ScaledTable): single precision is ~4× faster
and changes beliefs by ~1e-7, far below the 1e-4 stopping tolerance."""

SIDES: tuple[str, ...] = ("l", "r")


@dataclass(frozen=True)
class EvidenceParams:
    """How limb evidence is measured; lengths in shoulder widths (the person frame's unit).

    Adult upper arms are about 0.72 and forearms 0.56 shoulder widths long, so 1.2 leaves room for
    a girdle estimate that is too narrow while skipping most candidate pairs.

    ``logistic_scale`` and ``logistic_offset`` are Eq. (5)'s ``C`` and offset, as motion-pixel
    counts divided by the squared unit, so that the same values hold at any image scale; the
    defaults are their maximum-likelihood fit on the front training clips (``workbench train
    priors --calibrate``, recorded in the shipped ``front.npz``).

    ``upper_arm_evidence`` chooses what the upper arm's logistic reads: ``count``, Eq. (5)'s
    number of motion pixels, or ``fill``, the share of its rectangle's pixels that are motion
    pixels (logistic ``fill_scale``, ``fill_offset``). A count grows with the rectangle's length,
    so along a moving arm it favoured the longest upper arm in reach: the elbow placed on the
    forearm, on 85–92% of the wrong elbows of the held-out punch. The fill does not grow with
    length, and the lower arm's count, which does, then pulls the elbow back toward the shoulder;
    the lower arm read as a fill too did worse. ``fill`` and its values were chosen on the
    training clips (``benchmarks/multiframe_params.py``; ``notes/paper000_inference.md``,
    session 7).

    The wrists' own evidence is the paper's hand detector: ``wrist_skin`` is the log-odds of a
    wrist candidate that is a skin blob (a hand) over one found by motion alone, and
    ``wrist_separation`` the log penalty of two wrists within :data:`HAND_SPAN` of each other —
    one hand cannot be both.

    Where a frame comes with a foreground mask (a still camera's silhouette), each limb also gets
    ``foreground_weight`` × the log logistic (scale ``foreground_scale``, per unit²) of its band
    contrast in that mask (:func:`~plugins.inference.limb_evidence.limb_band_contrast`): the
    evidence of a limb that does not move.
    """

    limb_width: float = 0.25
    max_upper_arm: float = 1.2
    max_lower_arm: float = 1.2
    logistic_scale: float = 0.0197
    logistic_offset: float = 0.1
    wrist_skin: float = 10.0
    wrist_separation: float = 3.0
    foreground_weight: float = 1.0
    foreground_scale: float = 0.02
    upper_arm_evidence: Literal["count", "fill"] = "fill"
    fill_scale: float = 0.1
    fill_offset: float = 0.3


HAND_SPAN = 0.3
"""Shoulder widths: about a hand's length, the closest two wrists' centres come without touching."""


@dataclass
class FrameObservation:
    """One frame's input to the model: candidate positions (pixels, ``K × 2``) of the four state
    joints, the shoulder-girdle candidates of each side (best first) with their prior scores in
    (0, 1], the motion-energy image, and per wrist which of its candidates are skin-blob hands."""

    frame: int
    candidates: dict[str, np.ndarray]
    shoulders: dict[str, np.ndarray]
    energy: MotionPixelSums
    shoulder_scores: dict[str, np.ndarray] = field(default_factory=dict)
    hands: dict[str, np.ndarray] = field(default_factory=dict)
    foreground: MotionPixelSums | None = None

    @property
    def person(self) -> PersonFrame:
        return PersonFrame.from_shoulders(self.shoulders["l"][0], self.shoulders["r"][0])


@dataclass
class FrameEvidence:
    """The view-independent evidence of one frame, computed once and shared by every view and
    every window the frame is part of."""

    observation: FrameObservation
    params: EvidenceParams
    log_upper: dict[str, np.ndarray]  # side → K_elbow, log P(x_upper | shoulder, elbow)
    log_lower: dict[str, np.ndarray]  # side → K_elbow × K_wrist, log P(x_lower | elbow, wrist)
    log_hand: dict[str, np.ndarray]  # side → K_wrist, log-odds of the wrist candidate being a hand
    log_wrist_pair: np.ndarray  # K_wrist_l × K_wrist_r, the two wrists' separation term
    # The frame's network terms under each view's priors and its temporal links to the frames
    # after it, filled by arm_network: a sliding window meets each frame up to `window` times.
    factors: dict[int, tuple[list[np.ndarray], list[np.ndarray]]] = field(default_factory=dict)
    links: dict[tuple[int, float], list[np.ndarray]] = field(default_factory=dict)
    # The same tables as loopy sum-product multiplies by them (bp.ScaledTable), keyed like the two
    # above: exponentiating a window's tables costs more than its BP iterations.
    scaled_lower: dict[int, list[ScaledTable]] = field(default_factory=dict)
    scaled_links: dict[tuple[int, float], list[ScaledTable]] = field(default_factory=dict)
    scaled_wrist_pair: ScaledTable | None = None
    # Per prior grid, the grid cell of every candidate (STATE_JOINTS and the girdle's
    # ``shoulder_l``, ``shoulder_r``): every view of one grid looks its priors up at the same cells.
    cells: dict[PriorGrid, dict[str, np.ndarray]] = field(default_factory=dict)

    @property
    def person(self) -> PersonFrame:
        return self.observation.person

    @cached_property
    def wrists_can_meet(self) -> bool:
        """Whether any pair of wrist candidates is closer than a hand (else the wrists' separation
        term is constant and stays out of the network)."""
        return bool(np.any(self.log_wrist_pair))

    def grid_cells(self, grid: PriorGrid) -> dict[str, np.ndarray]:
        """:attr:`cells` of ``grid``, found in one pass over all the frame's candidates."""
        if grid not in self.cells:
            obs = self.observation
            named = {**{name: obs.candidates[name] for name in STATE_JOINTS},
                     **{f"shoulder_{side}": obs.shoulders[side] for side in SIDES}}
            cells = grid.index(self.person.normalise(np.concatenate(list(named.values()))))
            bounds = np.cumsum([0] + [len(points) for points in named.values()])
            self.cells[grid] = {name: cells[bounds[k] : bounds[k + 1]] for k, name in enumerate(named)}
        return self.cells[grid]


def _log_likelihood(counts: np.ndarray, unit: float, params: EvidenceParams) -> np.ndarray:
    return log_limb_likelihood(
        counts / unit**2, scale=params.logistic_scale, offset=params.logistic_offset
    )


def _count_log_likelihood(counts: np.ndarray, unit: float, params: EvidenceParams) -> np.ndarray:
    """Eq. (5) of a frame's limb ``counts`` (:func:`_log_likelihood`), tabulated over their range."""
    return _tabulated(lambda energy: _log_likelihood(energy, unit, params), counts)


def _foreground_log_likelihood(contrast: np.ndarray, unit: float, params: EvidenceParams) -> np.ndarray:
    return params.foreground_weight * log_limb_likelihood(
        contrast / unit**2, scale=params.foreground_scale
    )


def _tabulated(function, keys: np.ndarray) -> np.ndarray:
    """``function(keys)`` of integer ``keys``, evaluated once per value of their range when that is
    shorter than they are (a frame's limb counts: a few hundred values over ~50 000 pairs) and
    looked up. The same numbers: numpy's arithmetic and logarithms of an entry do not depend on
    the array it is in."""
    if keys.size == 0:
        return function(keys)
    low, high = int(keys.min()), int(keys.max())
    if high - low + 1 >= keys.size:
        return function(keys)
    return function(np.arange(low, high + 1))[keys - low]


def _squared_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``|a_i − b_j|²`` of every pair of points (``len(a) × len(b)``), summed x² + y² as
    ``np.einsum`` and ``np.linalg.norm`` sum it, each coordinate's differences in place: a 3-D
    difference and a reduction over it cost five times as much."""
    squared = a[:, None, 0] - b[None, :, 0]
    squared *= squared
    down = a[:, None, 1] - b[None, :, 1]
    down *= down
    squared += down
    return squared


def _upper_arm_log_likelihood(counts: np.ndarray, limb: Limb, unit: float,
                              params: EvidenceParams) -> np.ndarray:
    """The upper arms' evidence of their motion-pixel ``counts`` (``len(starts) × len(ends)``):
    Eq. (5) of the count, or for ``fill`` its logistic of the share of each rectangle's pixels
    that moved, ``E / (|b − a| · w)`` (a rectangle shorter than a pixel taken as one pixel long)."""
    if params.upper_arm_evidence == "count":
        return _count_log_likelihood(counts, unit, params)
    lengths = np.maximum(np.sqrt(_squared_distances(limb.starts, limb.ends)), 1.0)
    return log_limb_likelihood(counts / (lengths * params.limb_width * unit),
                               scale=params.fill_scale, offset=params.fill_offset)


def frame_evidence(observation: FrameObservation, params: EvidenceParams) -> FrameEvidence:
    """Count motion pixels in every upper-arm and lower-arm rectangle of the frame's candidates and
    map them through Eq. (5), adding the foreground's band contrast when the frame has one; score
    each wrist candidate by whether it is a hand, and each pair of wrists by their separation."""
    unit = observation.person.unit
    width = params.limb_width * unit
    # Every limb of the frame in one pass; the foreground's rectangles of the limb width are the
    # energy's, and its band contrast also needs those three times as wide.
    layers = [(observation.energy, width)]
    with_foreground = observation.foreground is not None and params.foreground_weight > 0
    if with_foreground:
        layers += [(observation.foreground, width), (observation.foreground, 3.0 * width)]
    limbs, log_hand = {}, {}
    for side in SIDES:
        elbows, wrists = observation.candidates[f"elbow_{side}"], observation.candidates[f"wrist_{side}"]
        limbs["upper", side] = Limb(observation.shoulders[side][:1], elbows, params.max_upper_arm * unit)
        limbs["lower", side] = Limb(elbows, wrists, params.max_lower_arm * unit)
        hands = observation.hands.get(f"wrist_{side}", np.zeros(len(wrists), dtype=bool))
        log_hand[side] = params.wrist_skin * hands.astype(np.float64)
    # Both sides' lower arms are one set of rectangles when the sides share their candidates (a
    # uniform grid over the whole frame): counted, and mapped through Eq. (5), once.
    shared_lower = all(
        np.array_equal(observation.candidates[f"{joint}_l"], observation.candidates[f"{joint}_r"])
        for joint in ("elbow", "wrist")
    )
    if shared_lower:
        del limbs["lower", "r"]
    log_limb = {}
    for key, counts in zip(limbs, limb_counts(layers, list(limbs.values())), strict=True):
        if key[0] == "upper":
            log_limb[key] = _upper_arm_log_likelihood(counts[0], limbs[key], unit, params)
        else:
            log_limb[key] = _count_log_likelihood(counts[0], unit, params)
        if with_foreground:
            log_limb[key] = log_limb[key] + _tabulated(
                lambda twice: _foreground_log_likelihood(twice / 2.0, unit, params),
                twice_band_contrast(counts[1], counts[2]),
            )
    if shared_lower:
        log_limb["lower", "r"] = log_limb["lower", "l"]
    log_upper = {side: log_limb["upper", side][0] for side in SIDES}
    log_lower = {side: log_limb["lower", side] for side in SIDES}
    gap = np.sqrt(_squared_distances(observation.candidates["wrist_l"], observation.candidates["wrist_r"]))
    log_wrist_pair = np.where(gap < HAND_SPAN * unit, -params.wrist_separation, 0.0)
    return FrameEvidence(observation, params, log_upper, log_lower, log_hand, log_wrist_pair)


def frame_factors(
    evidence: FrameEvidence, priors: ArmPriors
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """One frame's terms of Eq. (8) under ``priors``: the log unary of each state joint (in
    :data:`STATE_JOINTS` order) and the log lower-arm pairwise of each side (evidence × prior)."""
    key = id(priors)
    if key in evidence.factors:
        return evidence.factors[key]
    cells = evidence.grid_cells(priors.grid)
    terms: dict[str, np.ndarray] = {}
    lower = []
    for side in SIDES:
        shoulder, elbow, wrist = f"shoulder_{side}", f"elbow_{side}", f"wrist_{side}"
        prior_upper = priors.log_pair_of_cells((shoulder, elbow), cells[shoulder][:1], cells[elbow])[0]
        # The shoulder is observed, so P_se becomes an elbow term; Eq. (8) divides the elbow,
        # which has two spatial neighbours, by its marginal once.
        terms[elbow] = (
            evidence.log_upper[side] + prior_upper - priors.log_marginal_of_cells(elbow, cells[elbow])
        )
        terms[wrist] = evidence.log_hand[side]
        lower.append(
            evidence.log_lower[side] + priors.log_pair_of_cells((elbow, wrist), cells[elbow], cells[wrist])
        )
    evidence.factors[key] = ([terms[name] for name in STATE_JOINTS], lower)
    return evidence.factors[key]


def _log_link(before: np.ndarray, after: np.ndarray, sigma: float) -> np.ndarray:
    """Eq. (12)'s log link ``−|s^t − s^{t+1}|² / (2σ²)`` of every pair of points (``σ`` in pixels)."""
    squared = _squared_distances(before, after)
    return np.divide(np.negative(squared, out=squared), 2.0 * sigma**2, out=squared)


def _link_sigma(before: FrameEvidence, after: FrameEvidence, temporal_sigma: float) -> float:
    """Eq. (12)'s ``σ`` in pixels: ``temporal_sigma`` shoulder widths of the two frames' mean unit."""
    return temporal_sigma * (before.person.unit + after.person.unit) / 2.0


def temporal_links(
    before: FrameEvidence, after: FrameEvidence, temporal_sigma: float
) -> list[np.ndarray]:
    """Eq. (12)'s log ``P(s^t, s^{t+1}) = −|s^t − s^{t+1}|² / (2σ²)`` (up to a constant) of each
    state joint between two consecutive frames, ``σ`` in shoulder widths of their mean unit."""
    key = (after.observation.frame, temporal_sigma)
    if key in before.links:
        return before.links[key]
    sigma = _link_sigma(before, after, temporal_sigma)
    links: list[np.ndarray] = []
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    for name in STATE_JOINTS:
        pair = before.observation.candidates[name], after.observation.candidates[name]
        # Joints with the same candidates (a uniform grid over the whole frame: all four) share
        # one table.
        same = next((k for k, (a, b) in enumerate(pairs)
                     if np.array_equal(a, pair[0]) and np.array_equal(b, pair[1])), None)
        pairs.append(pair)
        if same is not None:
            links.append(links[same])
            continue
        links.append(_log_link(*pair, sigma))
    before.links[key] = links
    return links


def _scaled_links(
    before: FrameEvidence, after: FrameEvidence, temporal_sigma: float
) -> list[ScaledTable]:
    """:func:`temporal_links` as :class:`~plugins.inference.bp.ScaledTable` s, made once per
    frame pair (and once per distinct table)."""
    key = (after.observation.frame, temporal_sigma)
    if key not in before.scaled_links:
        links = temporal_links(before, after, temporal_sigma)
        made: dict[int, ScaledTable] = {}
        for link in links:
            if id(link) not in made:
                made[id(link)] = scaled_table(link, LOOPY_TABLE_DTYPE)
        before.scaled_links[key] = [made[id(link)] for link in links]
    return before.scaled_links[key]


_LOWER_ARMS = tuple((STATE_JOINTS.index(f"elbow_{side}"), STATE_JOINTS.index(f"wrist_{side}")) for side in SIDES)
_WRISTS = (STATE_JOINTS.index("wrist_l"), STATE_JOINTS.index("wrist_r"))


def arm_network(
    evidences: Sequence[FrameEvidence],
    priors: ArmPriors,
    temporal_sigma: float = 0.25,
    *,
    scaled: bool = False,
) -> PairwiseMarkovNetwork:
    """The Markov network of a window of frames (one frame: the single-frame model).

    Node ``4·t + k`` is joint ``STATE_JOINTS[k]`` of the ``t``-th frame. ``temporal_sigma`` is Eq.
    (12)'s ``σ`` in shoulder widths (of the two frames' mean unit). ``scaled``: the network also
    carries its tables as loopy sum-product uses them, cached per frame like the tables.
    """
    unary: list[np.ndarray] = []
    edges: list[tuple[int, int]] = []
    pairwise: list[np.ndarray] = []
    scaled_pairwise: list[ScaledTable] = []
    for t, evidence in enumerate(evidences):
        base = 4 * t
        terms, lower = frame_factors(evidence, priors)
        unary.extend(terms)
        edges.extend((base + elbow, base + wrist) for elbow, wrist in _LOWER_ARMS)
        pairwise.extend(lower)
        if scaled:
            key = id(priors)
            if key not in evidence.scaled_lower:
                evidence.scaled_lower[key] = [scaled_table(table, LOOPY_TABLE_DTYPE) for table in lower]
            scaled_pairwise.extend(evidence.scaled_lower[key])
        # Without a pair of wrists closer than a hand the edge would be constant: leave it out.
        if evidence.wrists_can_meet:
            edges.append((base + _WRISTS[0], base + _WRISTS[1]))
            pairwise.append(evidence.log_wrist_pair)
            if scaled:
                if evidence.scaled_wrist_pair is None:
                    evidence.scaled_wrist_pair = scaled_table(evidence.log_wrist_pair, LOOPY_TABLE_DTYPE)
                scaled_pairwise.append(evidence.scaled_wrist_pair)
        if t > 0:
            for k, link in enumerate(temporal_links(evidences[t - 1], evidence, temporal_sigma)):
                edges.append((base - 4 + k, base + k))
                pairwise.append(link)
            if scaled:
                scaled_pairwise.extend(_scaled_links(evidences[t - 1], evidence, temporal_sigma))
    return PairwiseMarkovNetwork(unary, edges, pairwise, scaled_pairwise if scaled else None)


Inference = Literal["marginal", "map"]
LoopySchedule = Literal["sequential", "flooding"]


@dataclass
class ArmEstimate:
    """The winning view's configuration for one frame of a window.

    ``joints`` holds pixel positions of the four state joints (the elbows refined about their
    chosen candidates, :func:`refine_elbows`) and of the refined shoulders; ``chosen`` the state
    index of each state joint; ``beliefs`` its normalised belief over its
    candidates, and ``history`` those beliefs before the first BP iteration and after each one.
    """

    view: str
    view_scores: dict[str, float]
    joints: dict[str, np.ndarray]
    chosen: dict[str, int]
    beliefs: dict[str, np.ndarray]
    history: dict[str, np.ndarray] = field(default_factory=dict)
    iterations: int = 0
    converged: bool = True


def refine_shoulders(
    evidence: FrameEvidence, elbows: Mapping[str, np.ndarray], priors: ArmPriors
) -> dict[str, np.ndarray]:
    """Pick each side's shoulder among its girdle candidates given the chosen elbow (§4.1.2: "after
    inference ... optimize positions of shoulders, based on estimated position of elbows"): the
    candidate whose upper arm to that elbow has the most likely evidence times prior, times the
    girdle hypothesis' own prior score — a wrong elbow must not drag a sound girdle along."""
    obs, person, params = evidence.observation, evidence.person, evidence.params
    refined = {side: obs.shoulders[side][0] for side in SIDES if len(obs.shoulders[side]) == 1}
    open_sides = [side for side in SIDES if side not in refined]
    arm = {side: np.asarray(elbows[side], dtype=np.float64).reshape(1, 2) for side in open_sides}
    # Both sides' upper arms in one count: each call has a fixed cost that two tiny ones pay twice.
    limbs = [Limb(obs.shoulders[side], arm[side], params.max_upper_arm * person.unit) for side in open_sides]
    upper_arms = limb_counts([(obs.energy, params.limb_width * person.unit)], limbs) if open_sides else []
    for side, limb, counts in zip(open_sides, limbs, upper_arms, strict=True):
        shoulders, elbow = obs.shoulders[side], arm[side]
        log_upper = _upper_arm_log_likelihood(counts[0], limb, person.unit, params)[:, 0]
        prior = priors.log_pair_of_cells(
            (f"shoulder_{side}", f"elbow_{side}"), evidence.grid_cells(priors.grid)[f"shoulder_{side}"],
            priors.grid.index(person.normalise(elbow)),
        )[:, 0]
        hypothesis = np.log(obs.shoulder_scores.get(side, np.ones(len(shoulders))))
        refined[side] = shoulders[
            int(np.argmax(log_upper + prior + hypothesis))
        ]
    return refined


ELBOW_REFINE_RADIUS = 0.25
"""Shoulder widths an elbow may move from its chosen candidate (:func:`refine_elbows`): the best of
0.1, 0.15 and 0.25 on the training clips (multi-frame FER over all views: 0.659 without, 0.643
with, the temporal links included; ``benchmarks/multiframe_params.py``). Wider was no better
once the motion energy was centred: 0.5 gave the same 0.627 (notes, session 8)."""

ELBOW_REFINE_STEPS = 4
"""Points of the elbow refinement's square lattice per radius (:func:`refine_elbows`)."""


def refinement_offsets(reach: float) -> np.ndarray:
    """The points of a square lattice (:data:`ELBOW_REFINE_STEPS` per ``reach``) within ``reach``
    pixels of the origin, ``N × 2``; the origin among them."""
    axis = np.linspace(-reach, reach, 2 * ELBOW_REFINE_STEPS + 1)
    offsets = np.stack(np.meshgrid(axis, axis), axis=-1).reshape(-1, 2)
    return offsets[np.einsum("ij,ij->i", offsets, offsets) <= reach**2 * (1 + 1e-9)]


def refine_elbows(
    evidence: FrameEvidence,
    joints: Mapping[str, np.ndarray],
    priors: ArmPriors,
    radius: float,
    neighbours: Sequence[tuple[FrameEvidence, Mapping[str, np.ndarray]]] = (),
    temporal_sigma: float = 0.25,
) -> dict[str, np.ndarray]:
    """Move each side's chosen elbow to the most likely point within ``radius`` shoulder widths of
    it, every other joint of the window held where inference put it: on a lattice of points about
    the elbow, the terms of the posterior that involve it — both limbs' evidence, their priors and
    the elbow's marginal (Eq. 8), and Eq. (12)'s links to the same elbow in the ``neighbours``
    (the adjacent frames of a window, each with its chosen joints).

    An elbow candidate is where the detector met a border of motion, so the chosen one can lie
    beside the elbow that the limbs' evidence puts between the candidates."""
    obs = evidence.observation
    offsets = refinement_offsets(radius * evidence.person.unit)
    candidates = dict(obs.candidates)
    for side in SIDES:
        candidates[f"elbow_{side}"] = np.asarray(joints[f"elbow_{side}"], dtype=np.float64) + offsets
        candidates[f"wrist_{side}"] = np.asarray(joints[f"wrist_{side}"], dtype=np.float64).reshape(1, 2)
    local = frame_evidence(replace(obs, candidates=candidates, hands={}), evidence.params)
    unary, lower = frame_factors(local, priors)
    refined = {}
    for k, side in enumerate(SIDES):
        name = f"elbow_{side}"
        score = unary[STATE_JOINTS.index(name)] + lower[k][:, 0]
        for other, other_joints in neighbours:
            sigma = _link_sigma(evidence, other, temporal_sigma)
            score = score + _log_link(candidates[name], other_joints[name][None], sigma)[:, 0]
        refined[side] = candidates[name][int(np.argmax(score))]
    return refined


def _run(
    networks: Sequence[PairwiseMarkovNetwork],
    inference: Inference,
    record: Sequence[int],
    loopy_schedule: LoopySchedule,
    max_iterations: int,
    tolerance: float,
    damping: float,
) -> list[tuple[BeliefPropagationResult, np.ndarray]]:
    """BP on one window under every view's priors (same graph and state sets): a single frame is a
    forest, solved exactly per view; a loopy window runs all views in one batched call."""
    mode = "max" if inference == "map" else "sum"
    if networks[0].is_forest():
        results = [belief_propagation(n, mode=mode, schedule="tree", record=record) for n in networks]
    else:
        results = belief_propagation_many(
            networks, mode=mode, schedule=loopy_schedule, max_iterations=max_iterations,
            tolerance=tolerance, damping=damping, record=record,
        )
    runs = []
    for network, result in zip(networks, results, strict=True):
        if mode == "max":
            states = map_configuration(network, result)
        else:
            states = np.array([int(np.argmax(b)) for b in result.log_beliefs])
        runs.append((result, states))
    return runs


def infer_arms(
    evidences: Sequence[FrameEvidence],
    priors_by_view: Mapping[str, ArmPriors],
    *,
    output_index: int = 0,
    temporal_sigma: float = 0.25,
    inference: Inference = "marginal",
    schedule: LoopySchedule = "sequential",
    max_iterations: int = 30,
    tolerance: float = 1e-4,
    damping: float = 0.0,
    elbow_refine_radius: float = ELBOW_REFINE_RADIUS,
) -> ArmEstimate:
    """Infer the arm joints of a window of frames under each view's priors and keep the best view.

    Parameters
    ----------
    evidences : sequence of FrameEvidence
        The frames of the window, in time order (one frame: the single-frame model).
    priors_by_view : mapping of str to ArmPriors
        The learned ``P_ij`` of every view to consider.
    output_index : int
        Which frame of the window to report (its centre, or the latest for low latency).
    temporal_sigma : float
        Eq. (12)'s ``σ``, in shoulder widths.
    inference : {"marginal", "map"}
        ``marginal``: sum-product beliefs, each joint at its most believed state (the paper);
        ``map``: max-product, the jointly most probable configuration.
    schedule, max_iterations, tolerance, damping
        Loopy BP controls (:func:`~plugins.inference.bp.belief_propagation`); a single frame is a
        forest and gets one exact two-pass sweep. All views' windows run in one batched call
        (:func:`~plugins.inference.bp.belief_propagation_many`), each stopping at its own
        convergence.
    elbow_refine_radius : float
        After inference, each reported elbow moves to its most likely point within this many
        shoulder widths, the window's other joints held (:func:`refine_elbows`, with the temporal
        links to the adjacent frames' elbows; 0: the chosen candidate).

    Returns
    -------
    ArmEstimate
        The view whose configuration has the highest unnormalised log posterior (Eq. 8 with the
        window's temporal terms) — ``view_scores`` lists every view's — and that configuration.
    """
    if not priors_by_view:
        raise ValueError("infer_arms needs the priors of at least one view")
    record = [4 * output_index + k for k in range(4)]
    views = list(priors_by_view)
    loopy = len(evidences) > 1
    networks = [arm_network(evidences, priors_by_view[view], temporal_sigma,
                            scaled=loopy and inference == "marginal") for view in views]
    runs = _run(networks, inference, record, schedule, max_iterations, tolerance, damping)
    scores = {view: network.log_score(states)
              for view, network, (_, states) in zip(views, networks, runs, strict=True)}
    best = max(range(len(views)), key=lambda v: (scores[views[v]], -v))  # ties: the first view
    view, priors, (result, states) = views[best], priors_by_view[views[best]], runs[best]
    evidence = evidences[output_index]
    candidates = evidence.observation.candidates
    chosen = {name: int(states[record[k]]) for k, name in enumerate(STATE_JOINTS)}
    joints = {name: candidates[name][chosen[name]] for name in STATE_JOINTS}
    if elbow_refine_radius > 0:
        # The adjacent frames' chosen joints, the window's other nodes as inference left them.
        neighbours = [
            (evidences[t], {name: evidences[t].observation.candidates[name][states[4 * t + k]]
                            for k, name in enumerate(STATE_JOINTS)})
            for t in (output_index - 1, output_index + 1) if 0 <= t < len(evidences)
        ]
        elbows = refine_elbows(evidence, joints, priors, elbow_refine_radius, neighbours, temporal_sigma)
        joints.update({f"elbow_{side}": elbows[side] for side in SIDES})
    shoulders = refine_shoulders(evidence, {s: joints[f"elbow_{s}"] for s in SIDES}, priors)
    joints.update({f"shoulder_{side}": shoulders[side] for side in SIDES})
    return ArmEstimate(
        view=view,
        view_scores=scores,
        joints=joints,
        chosen=chosen,
        # Only the reported nodes' (result.beliefs exponentiates every node's).
        beliefs={name: np.exp(result.log_beliefs[record[k]]) for k, name in enumerate(STATE_JOINTS)},
        history={name: result.history[record[k]] for k, name in enumerate(STATE_JOINTS)},
        iterations=result.iterations,
        converged=result.converged,
    )
