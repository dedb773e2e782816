"""One frame of paper 001's loop for one person (Fig. 2): choose rays, set ray and point forces,
simulate, describe the pose, query the database for the next prediction and the frame's label.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from plugins.ragdoll.backend import Ragdoll
from plugins.ragdoll.body import BODY_INDEX, CENTRE_WEIGHTS, JOINT_INDEX, body_centres, stature
from plugins.ragdoll.database import Match, MotionDatabase
from plugins.ragdoll.descriptor import heading_frame, pose_descriptor, temporal_descriptor
from plugins.ragdoll.rays import ANCHORS, SLOTS, choose_rays, nearest_point_on_ray, ray_scores


@dataclass(frozen=True)
class ControlSettings:
    """Gains are accelerations per metre of error (1/s²), so the response is mass-independent."""

    steps: int = 4
    ray_gain: float = 900.0
    prediction_gain: float = 40.0
    ray_sigma: float = 0.35
    min_score: float = 0.01
    swap_sides: bool = True
    neighbours: int = 1


def _slot_matrices(masses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per slot: weights of body centres (S×17) and joints (S×15) giving its point ``c``, and the
    share of its force each body takes (S×17, by mass)."""
    centre_w = np.zeros((len(SLOTS), len(masses)))
    joint_w = np.zeros((len(SLOTS), len(JOINT_INDEX)))
    share = np.zeros((len(SLOTS), len(masses)))
    for s, name in enumerate(SLOTS):
        anchor = ANCHORS[name]
        bodies = list(anchor.bodies)
        share[s, bodies] = masses[bodies] / masses[bodies].sum()
        if anchor.joint is not None:
            joint_w[s, JOINT_INDEX[anchor.joint]] = 1.0
        else:
            centre_w[s, bodies] = share[s, bodies]
    return centre_w, joint_w, share


def align_prediction(canonical: np.ndarray, joints: np.ndarray, up: np.ndarray) -> np.ndarray:
    """A canonical database pose (15, 3) placed on a ragdoll's pose: its pelvis, heading and size.

    The inverse of :func:`plugins.ragdoll.descriptor.canonical_pose` with the ragdoll's own frame.
    """
    frame = heading_frame(joints, up)
    return joints[JOINT_INDEX["pelvis"]] + stature(joints) * canonical @ frame.T


class PersonRagdoll:
    """A tracked person's ragdoll with its prediction and descriptor history."""

    def __init__(
        self,
        ragdoll: Ragdoll,
        up: np.ndarray,
        settings: ControlSettings,
        database: MotionDatabase | None,
    ) -> None:
        self.ragdoll = ragdoll
        self.up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        self.settings = settings
        self.database = database
        self.prediction: np.ndarray | None = None
        self.match: Match | None = None
        self.unseen = 0
        self.active_rays = np.zeros((0, 3))
        history = database.config.history if database is not None else 1
        self._history: deque[np.ndarray] = deque(maxlen=history)
        self._centre_w, self._joint_w, self._share = _slot_matrices(ragdoll.masses)
        self._slot_mass = self._share.astype(bool) @ ragdoll.masses

    def step(self, directions: np.ndarray, names: list[str], reliability: np.ndarray) -> Match | None:
        """Run one frame with the rays (R, 3 unit, camera frame) of this person's hints."""
        s = self.settings
        centres, joints = self.ragdoll.state()
        chosen_slots, chosen_dirs = self._choose(centres, joints, directions, names, reliability)
        self.active_rays = chosen_dirs
        slot_c = self._centre_w[chosen_slots]
        slot_j = self._joint_w[chosen_slots]
        share = self._share[chosen_slots]
        gain = s.ray_gain * self._slot_mass[chosen_slots]
        masses = self.ragdoll.masses
        pelvis = JOINT_INDEX["pelvis"]
        # The prediction's body centres relative to the pelvis, placed once per frame: within a
        # frame they follow the pelvis (the rays decide where the body is), not its small turns.
        offsets = None
        if self.prediction is not None:
            offsets = body_centres(align_prediction(self.prediction, joints, self.up) - joints[pelvis])
        point_gain = s.prediction_gain * masses[:, None]

        def forces(centres: np.ndarray, joints: np.ndarray) -> np.ndarray:
            c = slot_c @ centres + slot_j @ joints
            pull = gain[:, None] * (nearest_point_on_ray(c, chosen_dirs) - c)
            total = share.T @ pull
            if offsets is not None:
                total += point_gain * (joints[pelvis] + offsets - CENTRE_WEIGHTS @ joints)
            return total

        self.ragdoll.simulate(forces, s.steps)
        return self._predict()

    def _choose(
        self, centres: np.ndarray, joints: np.ndarray, directions: np.ndarray, names: list[str],
        reliability: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        if len(names) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
        points = self._centre_w @ centres + self._joint_w @ joints
        sigma = self.settings.ray_sigma * self.ragdoll.height
        scores = ray_scores(points, SLOTS, directions, names, reliability, sigma, self.settings.swap_sides)
        chosen = choose_rays(scores, self.settings.min_score)
        slots = np.flatnonzero(chosen >= 0)
        return slots, np.asarray(directions)[chosen[slots]]

    def _predict(self) -> Match | None:
        if self.database is None:
            return None
        _, joints = self.ragdoll.state()
        self._history.append(pose_descriptor(joints, self.up))
        config = self.database.config
        past = list(self._history)
        padded = [past[0]] * (config.history - len(past)) + past
        query = temporal_descriptor(np.array(padded), config.history, config.temporal, config.temporal_weight)[-1]
        self.match = self.database.query(query, k=self.settings.neighbours)[0]
        self.prediction = self.database.next_poses[self.match.index]
        return self.match

    @property
    def centre(self) -> np.ndarray:
        """The pelvis body's centre of mass (camera frame)."""
        return self.ragdoll.state()[0][BODY_INDEX["pelvis"]]
