"""Shoulder refinement after inference (Gao & Shi, §4.1.2): "after inference in the Markov network,
we use motion feature to optimize positions of shoulders, based on estimated position of elbows"."""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.messages import Joint2D, Mask, Person2D, Pose2D
from workbench import Input, Kind, Node, Output


def refine_shoulder(
    energy: np.ndarray,
    shoulder: np.ndarray,
    elbow: np.ndarray,
    width: float,
    radius: float,
    samples: int = 24,
    tie_break: float = 0.05,
) -> tuple[np.ndarray, float]:
    """The shoulder within ``radius`` px of ``shoulder`` whose upper-arm rectangle to ``elbow`` is
    best covered by motion energy; :func:`refine_shoulders` for one arm.

    Returns
    -------
    shoulder : ndarray
        The refined (x, y).
    coverage : float
        The share of the winning rectangle covered by motion.
    """
    refined, coverage = refine_shoulders(
        energy, np.asarray(shoulder)[None], np.asarray(elbow)[None], width, radius, samples, tie_break
    )
    return refined[0], float(coverage[0])


def refine_shoulders(
    energy: np.ndarray,
    shoulders: np.ndarray,
    elbows: np.ndarray,
    width: float,
    radius: float,
    samples: int = 24,
    tie_break: float = 0.05,
) -> tuple[np.ndarray, np.ndarray]:
    """For each arm (row of the S×2 ``shoulders`` and ``elbows``), the shoulder within ``radius``
    px of it whose upper-arm rectangle to the elbow is best covered by motion energy.

    Every integer offset in the disc is tried at once: each candidate's rectangle (``width`` px
    wide, from the candidate to the fixed elbow) is sampled on a ``samples`` × ``width`` grid and
    scored by the share of its samples that are motion pixels — the part evidence of the paper's
    Markov network, normalised for length. A penalty of ``tie_break`` × (offset / radius) prefers
    the assumed shoulder among equally covered ones; with no motion near the arm it is kept.

    All arms' rectangles are sampled together by :func:`cv2.remap`, a step along at a time, their
    samples laid out as along × across × candidate: with the candidates innermost numpy's loops
    run long, whereas (x, y) or the dozen samples across innermost cost several times the remap
    itself. A sample's x and y are the real and imaginary parts of one complex64, so one addition
    places both, and the result, viewed as float pairs, is remap's two-channel map.

    Returns
    -------
    shoulders : ndarray
        S×2 float64, the refined (x, y).
    coverage : ndarray
        S float, the share of each winning rectangle covered by motion.
    """
    shoulders = np.asarray(shoulders, np.float64).reshape(-1, 2)
    r = int(np.ceil(radius))
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    inside = dx * dx + dy * dy <= radius**2
    offsets = np.stack([dx[inside], dy[inside]], axis=1).astype(np.float32)
    starts = (shoulders.astype(np.float32)[:, None] + offsets).reshape(-1, 2)
    axis = np.repeat(np.asarray(elbows, np.float32).reshape(-1, 2), len(offsets), axis=0) - starts
    lengths = np.maximum(_norms(axis), 1e-6)
    normal = np.empty(len(starts), np.complex64)
    normal.real, normal.imag = -axis[:, 1] / lengths, axis[:, 0] / lengths
    t = np.linspace(0.0, 1.0, samples, dtype=np.float32)[:, None]
    u = np.linspace(-width / 2, width / 2, max(2, int(round(width))), dtype=np.float32)[:, None]
    # A real times x + i·y scales both coordinates exactly as apart (its zero imaginary part adds
    # only zeros), and one complex addition adds both.
    along = starts.view(np.complex64)[:, 0] + t * axis.view(np.complex64)[:, 0]
    across = u * normal
    # Sampled as bytes, which cv2.reduce sums without a conversion; the map one step along at a
    # time, in one small buffer: a map of every sample at once is megabytes of fresh memory, whose
    # page faults cost as much as the remap.
    mask = (np.asarray(energy) > 0).view(np.uint8)
    moving = np.empty((len(along) * len(across), len(starts)), np.uint8)
    at = np.empty_like(across)
    for step, row in enumerate(along):
        np.add(row, across, out=at)
        cv2.remap(
            mask, at.view(np.float32).reshape(len(across), -1, 2), None, cv2.INTER_NEAREST,
            dst=moving[step * len(across) : (step + 1) * len(across)],
        )
    # The share of each candidate's samples that move, divided as np.mean divides a float32 sum.
    hits = cv2.reduce(moving, 0, cv2.REDUCE_SUM, dtype=cv2.CV_32S)[0]
    coverage = (hits / len(moving)).astype(np.float32).reshape(len(shoulders), len(offsets))
    objective = coverage - tie_break * _norms(offsets) / max(radius, 1e-6)
    best = np.argmax(objective, axis=1)
    arms = np.arange(len(shoulders))
    moved = coverage.max(axis=1) > 0
    refined = np.where(moved[:, None], starts.reshape(len(shoulders), -1, 2)[arms, best], shoulders)
    return refined, np.where(moved, coverage[arms, best], 0.0)


def _norms(vectors: np.ndarray) -> np.ndarray:
    """The length of each row of ``vectors``: ``np.linalg.norm(vectors, axis=1)``'s arithmetic
    without its checks."""
    return np.sqrt(np.add.reduce(vectors * vectors, axis=1))


class RefineParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    radius_of_girdle: float = Field(0.25, gt=0, description="search radius / shoulder distance")
    width_of_girdle: float = Field(0.3, gt=0, description="upper-arm width / shoulder distance")


class RefineShoulders(Node):
    """Moves each shoulder to where motion best supports the upper arm to the chosen elbow."""

    name = "candidates.refine_shoulders"
    kind = Kind.PER_FRAME
    inputs = {"pose2d": Input(Pose2D, doc="inferred pose"), "energy": Input(Mask, doc="motion-energy image")}
    outputs = {"pose2d": Output(Pose2D, doc="the pose with refined shoulders")}
    Params: ClassVar[type[BaseModel]] = RefineParams
    doc = "Post-inference shoulder refinement from motion (paper 000, §4.1.2)."

    def process(self, frame: int, pose2d: Pose2D, energy: Mask) -> dict[str, Pose2D]:
        p = self.params
        people = []
        for person in pose2d.people:
            joints = dict(person.joints)
            if "shoulder_l" in joints and "shoulder_r" in joints:
                left, right = (np.array([joints[n].x, joints[n].y]) for n in ("shoulder_l", "shoulder_r"))
                girdle_width = float(np.linalg.norm(left - right))
                sides = [side for side in ("l", "r") if f"elbow_{side}" in joints and girdle_width > 0]
                if sides:
                    shoulders = [joints[f"shoulder_{side}"] for side in sides]
                    elbows = [joints[f"elbow_{side}"] for side in sides]
                    refined, _ = refine_shoulders(
                        energy.mask, np.array([[j.x, j.y] for j in shoulders]), np.array([[j.x, j.y] for j in elbows]),
                        p.width_of_girdle * girdle_width, p.radius_of_girdle * girdle_width,
                    )
                    for side, shoulder, (x, y) in zip(sides, shoulders, refined.tolist(), strict=True):
                        joints[f"shoulder_{side}"] = Joint2D(
                            x=x, y=y, confidence=shoulder.confidence, visible=shoulder.visible
                        )
            people.append(Person2D(id=person.id, joints=joints))
        return {"pose2d": Pose2D(people=people)}
