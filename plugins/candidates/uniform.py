"""Uniform candidates: every point of a grid over the region of interest (Gao & Shi, §4.1.2).

"Theoretically, these states can be obtained by uniformly sampling the space of interest": the
paper calls its detected candidates a speed-up that costs accuracy; this is the other side of that
comparison, interchangeable with ``candidates.detected`` in a spec.

The space of interest is where the arm can reach, and the girdle's error allows: a wrist's is the
grid points within the arm's reach of its own shoulder, an elbow's those within an upper arm's
(an elbow or wrist farther away is neither). The grid is laid over the box that holds both
wrists' discs. The network's tables and limb counts grow with the product of an elbow's and a
wrist's state counts, and the temporal links with the square of each.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.candidates.detected import SIDES, chosen_view, empty_candidates, joint_candidates
from plugins.candidates.girdle import Girdle, face_girdle
from plugins.messages import Candidates, Frame, ViewLabel
from plugins.messages.candidates import HAND_SCORE
from plugins.messages.features import Faces, SkinBlob, SkinBlobs
from workbench import Input, Kind, Node, Output


def region_of_interest(girdle: Girdle, reach_of_upper_arm: float, size: tuple[int, int]) -> tuple[int, int, int, int]:
    """The box ``(x0, y0, x1, y1)`` an arm can reach: both shoulders grown by the reach, clipped
    to the image of ``size = (width, height)``."""
    reach = reach_of_upper_arm * girdle.upper_arm
    shoulders = np.stack([girdle.left, girdle.right])
    x0, y0 = shoulders.min(axis=0) - reach
    x1, y1 = shoulders.max(axis=0) + reach
    width, height = size
    return (
        int(max(0, np.floor(x0))), int(max(0, np.floor(y0))),
        int(min(width - 1, np.ceil(x1))), int(min(height - 1, np.ceil(y1))),
    )


def grid_points(box: tuple[int, int, int, int], step: int) -> np.ndarray:
    """Every ``step``-th pixel of the box ``(x0, y0, x1, y1)`` (inclusive), centred in it, as K×2."""
    x0, y0, x1, y1 = box
    xs = np.arange(x0 + ((x1 - x0) % step) / 2, x1 + 1e-9, step)
    ys = np.arange(y0 + ((y1 - y0) % step) / 2, y1 + 1e-9, step)
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], axis=1).astype(np.float32)


def within_reach(points: np.ndarray, centre: np.ndarray, reach: float) -> np.ndarray:
    """Which of the ``points`` (K×2) are no farther than ``reach`` px from ``centre`` (K bools)."""
    return np.hypot(*(points - centre).T) <= reach


def hand_scores(points: np.ndarray, blobs: list[SkinBlob], step: float) -> np.ndarray:
    """Wrist scores of grid points: :data:`HAND_SCORE` + the blob's skin likelihood for a point
    within half a grid step (per axis) of a skin blob's box — so every blob has at least one — and
    :data:`HAND_SCORE` (not a hand) for the rest."""
    scores = np.full(len(points), HAND_SCORE, np.float32)
    for blob in blobs:
        x, y, w, h = blob.box
        gap_x = np.maximum(np.maximum(x - points[:, 0], points[:, 0] - (x + w)), 0.0)
        gap_y = np.maximum(np.maximum(y - points[:, 1], points[:, 1] - (y + h)), 0.0)
        near = (gap_x <= step / 2) & (gap_y <= step / 2)
        scores[near] = np.maximum(scores[near], HAND_SCORE + blob.score)
    return scores


ELBOW_REACH = 2.2
"""Upper arms: how far from the face's assumed shoulder a true elbow may lie — its upper arm and
the girdle's error. On the training clips' frames whose assumed shoulder is right (within 0.5
truth upper arms), 99.8% of elbows are within 2.2 and 99.96% within the box of both shoulders
grown by 2.6 (``benchmarks/joint_reach.py``); the held-out clips' results are the box's."""

WRIST_REACH = 2.8
"""Upper arms: how far from the face's assumed shoulder a true wrist may lie. On the same frames
97.6% of wrists are within 2.8 (3.0: 98.6%, 2.6: 93.6%) and 96.8% within the box of both shoulders
grown by 2.6, which the wrists shared before: the smallest disc that holds what that box held,
with ~20% fewer points than it (``benchmarks/joint_reach.py``)."""


class UniformParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    step: int = Field(8, ge=1, description="grid spacing, pixels")
    roi: Literal["reach", "frame"] = Field(
        "reach", description="each joint's reach about its own shoulder, or the whole frame"
    )
    reach_of_upper_arm: float = Field(
        WRIST_REACH, gt=0, description="wrists within this × upper arm of their shoulder"
    )
    elbow_reach_of_upper_arm: float = Field(
        ELBOW_REACH, gt=0, description="elbows within this × upper arm of their shoulder"
    )
    view: str = Field("auto", pattern="^(auto|front|left|right)$", description="girdle view; auto = the face's")


class UniformCandidates(Node):
    """Every grid point of the region of interest as a candidate of each elbow and wrist."""

    name = "candidates.uniform"
    kind = Kind.PER_FRAME
    inputs = {
        "image": Input(Frame, doc="only its size is used"),
        "faces": Input(Faces),
        "view": Input(ViewLabel, required=False, doc="overrides the view the face implies"),
        "blobs": Input(SkinBlobs, required=False, doc="skin blobs: grid points on one are hands"),
    }
    outputs = {"candidates": Output(Candidates)}
    Params: ClassVar[type[BaseModel]] = UniformParams
    doc = "Uniformly sampled candidate states (paper 000, §4.1.2, the alternative it leaves open)."

    def process(
        self,
        frame: int,
        image: Frame,
        faces: Faces,
        view: ViewLabel | None = None,
        blobs: SkinBlobs | None = None,
    ) -> dict[str, Candidates]:
        p = self.params
        height, width = image.image.shape[:2]
        if not faces.faces:
            return {"candidates": empty_candidates("uniform")}
        girdle = face_girdle(faces.faces[0], chosen_view(p.view, view))
        box = (0, 0, width - 1, height - 1)
        if p.roi == "reach":
            box = region_of_interest(girdle, p.reach_of_upper_arm, (width, height))
        lattice = grid_points(box, p.step)
        hands = hand_scores(lattice, blobs.blobs, p.step) if blobs is not None else np.ones(len(lattice))
        joints = {}
        for side in SIDES:
            shoulder = girdle.shoulder(side)
            joints[f"shoulder_{side}"] = joint_candidates(shoulder[None], np.ones(1))
            elbows, wrists = np.ones(len(lattice), bool), np.ones(len(lattice), bool)
            if p.roi == "reach":
                elbows = within_reach(lattice, shoulder, p.elbow_reach_of_upper_arm * girdle.upper_arm)
                wrists = within_reach(lattice, shoulder, p.reach_of_upper_arm * girdle.upper_arm)
            joints[f"elbow_{side}"] = joint_candidates(lattice[elbows], np.ones(int(elbows.sum())))
            joints[f"wrist_{side}"] = joint_candidates(lattice[wrists], hands[wrists])
        return {"candidates": Candidates(strategy="uniform", joints=joints)}
