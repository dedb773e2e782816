"""Synthetic upper bodies for the inference tests: arms drawn as motion energy, with exact truth."""

from __future__ import annotations

import cv2
import numpy as np

from plugins.inference.limb_evidence import MotionPixelSums
from plugins.inference.model import STATE_JOINTS, FrameObservation
from plugins.inference.priors import ArmPriors, PersonFrame, PriorGrid, histogram_priors

SHOULDERS = {"l": np.array([180.0, 80.0]), "r": np.array([140.0, 80.0])}  # facing the camera
UPPER, LOWER = 32.0, 26.0  # 0.8 and 0.65 shoulder widths of 40 px
PERSON = PersonFrame.from_shoulders(SHOULDERS["l"], SHOULDERS["r"])


def arm_pose(upper_angle: dict[str, float], lower_angle: dict[str, float]) -> dict[str, np.ndarray]:
    """Joint positions from angles (radians, 0 = straight out sideways, π/2 = straight down)."""
    pose = {}
    for side, sign in (("l", 1.0), ("r", -1.0)):
        a1, a2 = upper_angle[side], lower_angle[side]
        elbow = SHOULDERS[side] + UPPER * np.array([sign * np.cos(a1), np.sin(a1)])
        pose[f"shoulder_{side}"] = SHOULDERS[side]
        pose[f"elbow_{side}"] = elbow
        pose[f"wrist_{side}"] = elbow + LOWER * np.array([sign * np.cos(a2), np.sin(a2)])
    return pose


def random_pose(rng: np.random.Generator, low: float = -0.4, high: float = 0.9) -> dict[str, np.ndarray]:
    upper = {s: rng.uniform(low * np.pi, high * np.pi) for s in "lr"}
    lower = {s: upper[s] + rng.uniform(-0.2 * np.pi, 0.8 * np.pi) for s in "lr"}
    return arm_pose(upper, lower)


def draw_energy(pose: dict[str, np.ndarray], shape=(240, 320), thickness: int = 9) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    for side in "lr":
        for a, b in ((f"shoulder_{side}", f"elbow_{side}"), (f"elbow_{side}", f"wrist_{side}")):
            pa, pb = (tuple(int(v) for v in np.round(pose[j])) for j in (a, b))
            cv2.line(mask, pa, pb, 1, thickness)
    return mask


def grid_candidates(step: int = 10) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(60, 261, step), np.arange(20, 181, step))
    return np.stack([xs.ravel(), ys.ravel()], 1).astype(np.float64)


def observation(pose, frame=0, candidates=None, mask=None) -> FrameObservation:
    points = grid_candidates() if candidates is None else candidates
    return FrameObservation(
        frame=frame,
        candidates={name: points for name in STATE_JOINTS},
        shoulders={s: SHOULDERS[s][None] for s in "lr"},
        energy=MotionPixelSums.from_mask(draw_energy(pose) if mask is None else mask),
    )


def truth_priors(poses, view="front", grid=None) -> ArmPriors:
    grid = grid or PriorGrid()
    positions = {j: PERSON.normalise(np.array([p[j] for p in poses])) for j in poses[0]}
    return ArmPriors(view, grid, histogram_priors(positions, grid), "truth", ["walk"])
