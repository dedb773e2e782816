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
    best covered by motion energy.

    Every integer offset in the disc is tried at once: each candidate's rectangle (``width`` px
    wide, from the candidate to the fixed elbow) is sampled on a ``samples`` × ``width`` grid and
    scored by the share of its samples that are motion pixels — the part evidence of the paper's
    Markov network, normalised for length. A penalty of ``tie_break`` × (offset / radius) prefers
    the assumed shoulder among equally covered ones; with no motion near the arm it is kept.

    Returns
    -------
    shoulder : ndarray
        The refined (x, y).
    coverage : float
        The share of the winning rectangle covered by motion.
    """
    r = int(np.ceil(radius))
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    inside = dx**2 + dy**2 <= radius**2
    offsets = np.stack([dx[inside], dy[inside]], axis=1).astype(np.float32)
    starts = np.asarray(shoulder, np.float32) + offsets
    axis = np.asarray(elbow, np.float32) - starts
    lengths = np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-6)
    normal = np.stack([-axis[:, 1], axis[:, 0]], axis=1) / lengths
    t = np.linspace(0.0, 1.0, samples, dtype=np.float32)[None, :, None, None]
    u = np.linspace(-width / 2, width / 2, max(2, int(round(width))), dtype=np.float32)[None, None, :, None]
    points = starts[:, None, None] + t * axis[:, None, None] + u * normal[:, None, None]
    shape = (len(offsets), -1)
    map_x = points[..., 0].reshape(shape).astype(np.float32)
    map_y = points[..., 1].reshape(shape).astype(np.float32)
    moving = cv2.remap((np.asarray(energy) > 0).astype(np.float32), map_x, map_y, cv2.INTER_NEAREST)
    coverage = moving.mean(axis=1)
    if coverage.max() <= 0:
        return np.asarray(shoulder, np.float64), 0.0
    objective = coverage - tie_break * np.linalg.norm(offsets, axis=1) / max(radius, 1e-6)
    best = int(np.argmax(objective))
    return starts[best].astype(np.float64), float(coverage[best])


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
                for side in ("l", "r"):
                    shoulder, elbow = joints[f"shoulder_{side}"], joints.get(f"elbow_{side}")
                    if elbow is None or girdle_width <= 0:
                        continue
                    refined, _ = refine_shoulder(
                        energy.mask, np.array([shoulder.x, shoulder.y]), np.array([elbow.x, elbow.y]),
                        p.width_of_girdle * girdle_width, p.radius_of_girdle * girdle_width,
                    )
                    joints[f"shoulder_{side}"] = Joint2D(
                        x=float(refined[0]), y=float(refined[1]),
                        confidence=shoulder.confidence, visible=shoulder.visible,
                    )
            people.append(Person2D(id=person.id, joints=joints))
        return {"pose2d": Pose2D(people=people)}
