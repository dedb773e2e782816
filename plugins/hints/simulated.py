"""A simulated body-part detector: truth poses turned into hints with controlled, seeded noise.

Paper 001's image module (an Implicit Shape Model people detector whose features carry body-part
labels) yields per person a set of labelled points: "there can be more than, e.g., two feet in such
a set, while other parts like hands might not be found at all". On rendered clips the truth is
known, so this node produces such sets with every failure mode the paper describes — position
error, missing parts (more often when occluded), duplicates, false parts and left/right mix-ups —
at rates a spec sets, to measure how the ragdoll copes with each.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from plugins.messages import BodyPart, BodyPartHints, Person2D, PersonHints, Pose2D
from workbench import Input, Kind, Node, Output

PART_JOINTS: Mapping[str, Mapping[str, float]] = {
    "head": {"head": 1.0},
    # Midway between the shoulders' midpoint and the pelvis.
    "torso": {"shoulder_l": 0.25, "shoulder_r": 0.25, "pelvis": 0.5},
    "hand_l": {"wrist_l": 1.0},
    "hand_r": {"wrist_r": 1.0},
    "foot_l": {"ankle_l": 1.0},
    "foot_r": {"ankle_r": 1.0},
    "shoulder_l": {"shoulder_l": 1.0},
    "shoulder_r": {"shoulder_r": 1.0},
    "elbow_l": {"elbow_l": 1.0},
    "elbow_r": {"elbow_r": 1.0},
    "knee_l": {"knee_l": 1.0},
    "knee_r": {"knee_r": 1.0},
}
"""Each simulated part's position as a weighted mean of truth joints."""

DEFAULT_PARTS = ("head", "torso", "hand_l", "hand_r", "foot_l", "foot_r")


class PartNoise(BaseModel):
    """The simulated detector's failure model. Lengths are in torso lengths of the person
    (mid-shoulders to pelvis), so a setting means the same at any resolution or distance.

    The defaults are a moderate detector: parts land within about a tenth of a torso length,
    one in ten visible parts (and every other occluded one) is missed, and a person gets a false
    part every third frame or so.
    """

    model_config = ConfigDict(extra="forbid")
    position_sigma: float = Field(0.1, ge=0, description="Std of the position error per axis.")
    position_correlation: float = Field(
        0.6, ge=0, lt=1, description="Frame-to-frame correlation of a part's error (AR(1))."
    )
    drop_prob: float = Field(0.1, ge=0, le=1, description="P(a visible part is not detected).")
    occluded_drop_prob: float = Field(
        0.5, ge=0, le=1, description="P(a part whose truth is not visible is not detected)."
    )
    duplicate_prob: float = Field(0.05, ge=0, le=1, description="P(a detected part appears twice).")
    duplicate_sigma: float = Field(0.3, ge=0, description="Std of a duplicate's offset per axis.")
    false_parts_mean: float = Field(
        0.3, ge=0, description="Mean number (Poisson) of false parts per person per frame."
    )
    swap_prob: float = Field(0.05, ge=0, le=1, description="P(a left/right pair swaps labels).")
    reliability_scale: float = Field(
        0.25, gt=0, description="Error at which a part's reliability falls to exp(-1/2)."
    )
    reliability_jitter: float = Field(0.1, ge=0, description="Std of the noise on reliabilities.")


@dataclass(frozen=True)
class SimulatedParts:
    """One person's simulated detections; ``origin`` is 0 true part, 1 duplicate, 2 false part."""

    points: np.ndarray  # (K, 2) pixels
    labels: np.ndarray  # (K,) indices into the part names
    reliability: np.ndarray  # (K,)
    error: np.ndarray  # (K,) pixels from the truth of the labelled part
    origin: np.ndarray  # (K,)
    offset: np.ndarray  # (P, 2) this frame's correlated position error, torso lengths


def mirror_index(names: Sequence[str]) -> np.ndarray:
    """For each part name, the index of its left/right mirror in ``names`` (itself if none)."""
    index = {name: i for i, name in enumerate(names)}
    mirror = {"_l": "_r", "_r": "_l"}
    return np.array(
        [
            index.get(name[:-2] + mirror[name[-2:]], i) if name[-2:] in mirror else i
            for i, name in enumerate(names)
        ]
    )


def simulate_part_hints(
    truth: np.ndarray,
    visible: np.ndarray,
    names: Sequence[str],
    size: float,
    box: np.ndarray,
    noise: PartNoise,
    rng: np.random.Generator,
    previous_offset: np.ndarray | None = None,
) -> SimulatedParts:
    """Simulate one frame of a part detector for one person.

    1. Position error: an AR(1) process per part and axis, ``o_t = ρ o_{t-1} + √(1-ρ²) σ ε``,
       stationary with standard deviation ``σ`` torso lengths; detections sit at ``truth + o_t·L``.
    2. Left/right swap: each mirrored pair exchanges labels with probability ``swap_prob``.
    3. Drop-out: each part is missed with ``drop_prob``, or ``occluded_drop_prob`` if not visible.
    4. Duplicates: each detected part reappears, offset by ``N(0, duplicate_sigma·L)``, with
       ``duplicate_prob``.
    5. False parts: ``Poisson(false_parts_mean)`` points uniform in the person's box, random labels.
    6. Reliability: ``exp(-½ (e / (reliability_scale·L))²) + N(0, reliability_jitter)`` clipped to
       [0.01, 1], where ``e`` is the distance to the truth of the *claimed* label, so a swapped or
       false part is as unreliable as it is wrong.

    Parameters
    ----------
    truth : ndarray, shape (P, 2)
        True pixel position of each part in ``names``.
    visible : ndarray of bool, shape (P,)
    names : sequence of str
        Part names; left/right pairs are found by their ``_l`` / ``_r`` suffix.
    size : float
        The person's torso length L in pixels.
    box : ndarray, shape (4,)
        The person's box ``(x, y, w, h)``, where false parts fall.
    noise : PartNoise
    rng : numpy.random.Generator
    previous_offset : ndarray, shape (P, 2), optional
        Last frame's ``offset`` for this person; the error starts fresh when omitted.

    Returns
    -------
    SimulatedParts
    """
    truth = np.asarray(truth, dtype=np.float64).reshape(-1, 2)
    n_parts = len(truth)
    rho, sigma = noise.position_correlation, noise.position_sigma
    fresh = rng.standard_normal((n_parts, 2)) * sigma
    offset = (
        fresh if previous_offset is None else rho * previous_offset + np.sqrt(1 - rho**2) * fresh
    )
    observed = truth + offset * size

    claimed = np.arange(n_parts)
    mirror = mirror_index(names)
    pair_left = np.flatnonzero(mirror > claimed)
    swapped = pair_left[rng.random(len(pair_left)) < noise.swap_prob]
    claimed[swapped], claimed[mirror[swapped]] = mirror[swapped], swapped

    drop = np.where(np.asarray(visible, dtype=bool), noise.drop_prob, noise.occluded_drop_prob)
    kept = np.flatnonzero(rng.random(n_parts) >= drop)
    doubled = kept[rng.random(len(kept)) < noise.duplicate_prob]
    duplicates = (
        observed[doubled] + rng.standard_normal((len(doubled), 2)) * noise.duplicate_sigma * size
    )
    n_false = rng.poisson(noise.false_parts_mean) if n_parts else 0
    false_points = np.asarray(box[:2]) + rng.random((n_false, 2)) * np.asarray(box[2:])
    false_labels = rng.integers(0, max(n_parts, 1), n_false)

    points = np.concatenate([observed[kept], duplicates, false_points])
    labels = np.concatenate([claimed[kept], claimed[doubled], false_labels]).astype(np.int64)
    origin = np.repeat([0, 1, 2], [len(kept), len(doubled), n_false])
    error = np.linalg.norm(points - truth[labels], axis=1) if n_parts else np.zeros(0)
    reliability = np.exp(-0.5 * (error / (noise.reliability_scale * size)) ** 2)
    reliability = np.clip(
        reliability + rng.standard_normal(len(points)) * noise.reliability_jitter, 0.01, 1.0
    )
    order = rng.permutation(len(points))
    return SimulatedParts(
        points=points[order],
        labels=labels[order],
        reliability=reliability[order],
        error=error[order],
        origin=origin[order],
        offset=offset,
    )


def person_geometry(person: Person2D) -> tuple[float, np.ndarray] | None:
    """A person's torso length (pixels) and box (x, y, w, h) from their truth joints."""
    if not person.joints:
        return None
    xy = np.array([(joint.x, joint.y) for joint in person.joints.values()])
    low, high = xy.min(axis=0), xy.max(axis=0)
    joints = person.joints
    if {"shoulder_l", "shoulder_r", "pelvis"} <= joints.keys():
        mid_shoulder = np.array(
            [
                (joints["shoulder_l"].x + joints["shoulder_r"].x) / 2,
                (joints["shoulder_l"].y + joints["shoulder_r"].y) / 2,
            ]
        )
        size = float(np.linalg.norm(mid_shoulder - (joints["pelvis"].x, joints["pelvis"].y)))
    else:
        size = 0.0
    # A standing adult's torso is about 0.3 of the head-to-ankle extent.
    size = max(size, 0.3 * float(high[1] - low[1]), 1.0)
    margin = 0.25 * size
    return size, np.concatenate([low - margin, high - low + 2 * margin])


def truth_parts(person: Person2D, names: Sequence[str]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The parts of ``names`` whose joints the person has: names, positions (P×2), visibility."""
    present, points, visible = [], [], []
    for name in names:
        sources = PART_JOINTS[name]
        joints = [person.joints.get(joint) for joint in sources]
        if any(joint is None for joint in joints):
            continue
        weights = np.array(list(sources.values()))
        xy = np.array([(joint.x, joint.y) for joint in joints if joint is not None])
        present.append(name)
        points.append(weights @ xy / weights.sum())
        visible.append(all(joint is not None and joint.visible for joint in joints))
    return present, np.array(points).reshape(-1, 2), np.array(visible, dtype=bool)


class SimulatedHints(Node):
    """Body-part hints from truth 2D poses through a seeded, configurable failure model."""

    name = "hints.simulated"
    kind = Kind.STREAM
    inputs = {"pose": Input(Pose2D, doc="truth poses (e.g. truth.pose2d), one person per id")}
    outputs = {"hints": Output(BodyPartHints, doc="noisy labelled parts per person, truth ids")}
    doc = "Simulated part detector for controlled experiments: noise, drop-outs, duplicates, swaps."

    class Params(BaseModel):
        model_config = ConfigDict(extra="forbid")
        seed: int = 0
        parts: list[str] = Field(
            default_factory=lambda: list(DEFAULT_PARTS),
            description=f"Parts to detect, of: {', '.join(PART_JOINTS)}.",
        )
        noise: PartNoise = Field(default_factory=PartNoise)

        @field_validator("parts")
        @classmethod
        def known_parts(cls, parts: list[str]) -> list[str]:
            unknown = sorted(set(parts) - PART_JOINTS.keys())
            if unknown:
                raise ValueError(f"unknown parts {unknown}; choose from {list(PART_JOINTS)}")
            return parts

    def __init__(self, params, context):  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        self.rng = np.random.default_rng(params.seed)
        self.offsets: dict[tuple[int, tuple[str, ...]], np.ndarray] = {}

    def process(self, frame: int, pose: Pose2D) -> dict[str, BodyPartHints]:
        people = []
        offsets = {}
        for person in pose.people:
            geometry = person_geometry(person)
            if geometry is None:
                continue
            size, box = geometry
            names, truth, visible = truth_parts(person, self.params.parts)
            # The error process continues only while the person keeps the same set of parts.
            key = (person.id, tuple(names))
            simulated = simulate_part_hints(
                truth, visible, names, size, box, self.params.noise, self.rng, self.offsets.get(key)
            )
            offsets[key] = simulated.offset
            parts = [
                BodyPart(name=names[label], x=float(x), y=float(y), reliability=float(r))
                for (x, y), label, r in zip(
                    simulated.points, simulated.labels, simulated.reliability, strict=True
                )
            ]
            people.append(PersonHints(id=person.id, parts=parts, box=tuple(float(v) for v in box)))
        self.offsets = offsets
        return {"hints": BodyPartHints(people=people)}
