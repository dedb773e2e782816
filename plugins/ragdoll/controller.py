"""One frame of paper 001's loop for one person (Fig. 2): choose rays, set ray and point forces,
simulate, describe the pose, query the database for the next prediction and the frame's label.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.special import ndtr

from plugins.ragdoll.backend import Ragdoll
from plugins.ragdoll.body import BODY_INDEX, CENTRE_WEIGHTS, JOINT_INDEX, body_centres, stature
from plugins.ragdoll.database import Match, MotionDatabase
from plugins.ragdoll.descriptor import (
    heading_frame,
    hip_centre,
    pose_descriptor,
    seen_speed,
    temporal_descriptor,
)
from plugins.ragdoll.rays import (
    ANCHORS,
    SLOTS,
    choose_rays,
    ray_scores,
    travel_turn,
)
from plugins.ragdoll.rigid_track import RigidTrack, TrackSettings


@dataclass(frozen=True)
class ControlSettings:
    """Gains are accelerations per metre of error (1/s²), so the response is mass-independent."""

    steps: int = 6  # sub-steps per frame: 8 gave the same accuracy (notes/paper001.md, round 4)
    settle: int = 5  # passes of a person's first frame, time frozen, before the track starts
    max_trunk_tilt_deg: float = 60.0  # beyond it the pose is no walker's: its rays do not move the track
    ray_gain: float = 900.0
    prediction_gain: float = 300.0
    upright_gain: float = 50.0  # the trunk's pull over the hips (upright_force_matrix)
    ray_sigma: float = 0.35
    min_score: float = 0.01
    swap_sides: bool = False
    neighbours: int = 1
    fps: float = 30.0  # video frames per second, to read the hips' travel in m/s
    travel_speed: float = 0.5  # m/s above which the ragdoll turns to face its travel
    travel_smoothing: float = 0.7  # share of the previous velocity kept each frame
    max_turn_deg: float = 5.0  # most that turn per frame
    sight_scale: float = 0.07  # angular stature (rad) at which depth travel counts half (seen_speed)
    track: TrackSettings = field(default_factory=TrackSettings)  # where the ragdoll is (rigid_track)


def speed_and_spread(
    speed_of: Callable[[np.ndarray], float], velocity: np.ndarray, covariance: np.ndarray
) -> tuple[float, float]:
    """``speed_of(velocity)`` and its std for a velocity of ``covariance`` (3, 3), linearised.

    The gradient is taken by forward differences, so the speed's definition (``speed_of``, a norm
    of a linear map of the velocity) lives in one place.

    Examples
    --------
    >>> norm = lambda v: float(np.linalg.norm(v))
    >>> speed, spread = speed_and_spread(norm, np.array([3.0, 4.0, 0.0]), np.diag([1.0, 4.0, 9.0]))
    >>> round(speed, 3), round(spread, 3)
    (5.0, 1.709)
    """
    step = 1e-6
    speed = speed_of(velocity)
    gradient = np.array([speed_of(velocity + step * axis) - speed for axis in np.eye(3)]) / step
    return speed, float(np.sqrt(max(gradient @ covariance @ gradient, 0.0)))


SPEED_EDGES = np.linspace(0.0, 3.0, 13)
"""Edges of the speed cells (statures/s) a label's confidence is summed over; the last runs on."""


def speed_cells(speed: float, spread: float) -> tuple[np.ndarray, np.ndarray]:
    """Each speed cell's middle (13,) and the probability ``N(speed, spread²)`` gives it (13,).

    A speed is a norm, so the Gaussian folds at zero: ``P(|S| < a) = Φ((a − μ)/σ) − Φ((−a − μ)/σ)``.

    Examples
    --------
    >>> middles, shares = speed_cells(1.0, 0.2)
    >>> round(float(shares.sum()), 6), float(middles[np.argmax(shares)])
    (1.0, 0.875)
    """
    sigma = max(spread, 1e-9)
    below = ndtr((SPEED_EDGES - speed) / sigma) - ndtr((-SPEED_EDGES - speed) / sigma)
    shares = np.diff(np.append(below, 1.0))
    middles = SPEED_EDGES + 0.5 * (SPEED_EDGES[1] - SPEED_EDGES[0])
    return middles, shares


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


def point_force_matrix(masses: np.ndarray, gain: float) -> np.ndarray:
    """``K`` (17×15): how the internal point forces of :meth:`PersonRagdoll.step` depend on the joints.

    The pull on body ``b`` is ``gain · m_b · (hips + offset_b − centre_b)`` with the pelvis at the
    hips (:func:`hip_pelvis`), and :func:`internal_forces` removes its sum: all linear in the
    joints, so one matrix replaces the per-sub-step copies, averages and sums.
    """
    m = np.asarray(masses, dtype=np.float64)
    pelvis = JOINT_INDEX["pelvis"]
    hips = np.zeros(len(JOINT_INDEX))
    hips[[JOINT_INDEX["hip_l"], JOINT_INDEX["hip_r"]]] = 0.5
    to_hipped = np.eye(len(JOINT_INDEX))
    to_hipped[pelvis] = hips
    relative = np.outer(np.ones(len(m)), hips) - CENTRE_WEIGHTS @ to_hipped
    remove_net = np.eye(len(m)) - np.outer(m / m.sum(), np.ones(len(m)))
    return remove_net @ ((gain * m)[:, None] * relative)


UPRIGHT_BODIES = ("head", "spine")
"""The trunk: the bodies :func:`upright_force_matrix` pulls over the hips."""


def upright_force_matrix(masses: np.ndarray, gain: float) -> np.ndarray:
    """``U`` (17×15): ``U @ joints @ (I − u uᵀ)`` pulls the trunk over the hips, less its sum.

    Without gravity nothing but the prediction's net torque holds a ragdoll upright, and a tilt
    is cheap for the rays: it shortens the body in the image, which the track then reads as the
    person being nearer (the rigid fit scales the bundle by depth), so tilt and depth feed each
    other until the ragdoll lies down with its hips at the camera (notes/paper001.md, round 7).
    Each trunk body ``b`` is pulled by ``gain · m_b`` times its horizontal offset from the hips'
    vertical; removing the sum, as :func:`internal_forces` does, leaves a pure uprighting torque,
    so it never moves the ragdoll off its rays.
    """
    m = np.asarray(masses, dtype=np.float64)
    hips = np.zeros(len(JOINT_INDEX))
    hips[[JOINT_INDEX["hip_l"], JOINT_INDEX["hip_r"]]] = 0.5
    pull = np.zeros((len(m), len(JOINT_INDEX)))
    for name in UPRIGHT_BODIES:
        b = BODY_INDEX[name]
        pull[b] = gain * m[b] * (hips - CENTRE_WEIGHTS[b])
    remove_net = np.eye(len(m)) - np.outer(m / m.sum(), np.ones(len(m)))
    return remove_net @ pull


def align_prediction(
    canonical: np.ndarray, joints: np.ndarray, up: np.ndarray, frame: np.ndarray | None = None
) -> np.ndarray:
    """A canonical database pose (15, 3) placed on a ragdoll's pose: its hips, heading and size.

    The inverse of :func:`plugins.ragdoll.descriptor.canonical_pose` with the ragdoll's own frame
    (``frame``, its :func:`heading_frame`, when the caller has it already).
    """
    frame = heading_frame(joints, up) if frame is None else frame
    return hip_centre(joints) + stature(joints) * canonical @ frame.T


def internal_forces(forces: np.ndarray, masses: np.ndarray) -> np.ndarray:
    """``forces`` (B, 3) on bodies of ``masses`` (B,) less their sum, as a uniform acceleration.

    Paper 001's point forces (Fig. 4) pull each body toward its predicted centre, the prediction
    placed on the ragdoll's hips. While the pose differs from the prediction the pulls do not cancel,
    and since the targets move with the hips their sum keeps pushing the whole ragdoll — along the
    rays too, where nothing holds it — so it drifts off in depth. The prediction should shape the
    pose and leave placing it to the rays, so the net force is removed. The net torque stays: it is
    what keeps a ragdoll without gravity upright.

    Examples
    --------
    >>> internal_forces(np.array([[1.0, 0, 0], [3.0, 0, 0]]), np.ones(2))
    array([[-1.,  0.,  0.],
           [ 1.,  0.,  0.]])
    """
    f = np.asarray(forces, dtype=np.float64)
    m = np.asarray(masses, dtype=np.float64)
    return f - (m / m.sum())[:, None] * f.sum(axis=0)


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
        self._point_matrix = point_force_matrix(ragdoll.masses, settings.prediction_gain)
        self._upright_matrix = upright_force_matrix(ragdoll.masses, settings.upright_gain)
        self._horizontal = np.eye(3) - np.outer(self.up, self.up)
        self._upright_cos = float(np.cos(np.radians(settings.max_trunk_tilt_deg)))
        self._hips: np.ndarray | None = None
        self._velocity = np.zeros(3)
        self._described = (np.zeros((0, 3)), np.eye(3))  # the joints _predict last saw, their heading frame
        _, joints = ragdoll.state()
        self.track = RigidTrack(hip_centre(joints), 1.0 / settings.fps, settings.track)

    def step(self, directions: np.ndarray, names: list[str], reliability: np.ndarray) -> Match | None:
        """Run one frame with the rays (R, 3 unit, camera frame) of this person's hints; the
        frame's match, or None when no ray was usable."""
        if self.track.updates == 0:
            # A ragdoll starts in the rest pose, and the rays' depth of a rest-pose ragdoll is a
            # standing person's (a frontal runner's first frames read up to 22% too far): while
            # the pose settles, that depth moves with the pose, not with the person, and the
            # track's velocity learns the settling. So on a person's first frame the ragdoll
            # first takes the rays' pose, time frozen, held where the track starts (the box's
            # place and the box height's depth). The passes do not measure: a pose shaped at a
            # depth fits the rays there, so passes that each re-measured the place walked it off
            # with the pose — with few parts seen, 18% too far — and the first frames then read
            # the way back as an approach (notes/paper001.md, round 7). A pass without rays
            # would only coast: stop.
            for _ in range(self.settings.settle):
                if not self._pull(directions, names, reliability, None):
                    break
        if not self._pull(directions, names, reliability, self.track):
            # No ray (no hint, or only ones of no reliability: a tracker coasting its box) is no
            # evidence of the action: the ragdoll coasts on its track and prediction, and claims
            # no label, as it would for a frame the person is missing from.
            return None
        return self._predict()

    def _pull(
        self, directions: np.ndarray, names: list[str], reliability: np.ndarray, track: RigidTrack | None
    ) -> int:
        """One frame's ray and point forces, with ``track`` placing the ragdoll (None: a settling
        pass, held where this person's track starts); the rays used."""
        s = self.settings
        centres, joints = self.ragdoll.state()
        chosen_slots, chosen_dirs, chosen_reliability = self._choose(
            centres, joints, directions, names, reliability
        )
        self.active_rays = chosen_dirs
        slot_c = self._centre_w[chosen_slots]
        slot_j = self._joint_w[chosen_slots]
        share = self._share[chosen_slots]
        # A ray pulls as hard as it is reliable: a false or misplaced part, which the detector
        # marks unreliable, may still join the subset when its slot has nothing better, but it
        # must not drag the limb as far as a good detection would.
        gain = s.ray_gain * self._slot_mass[chosen_slots] * chosen_reliability
        # The rays say where the person is: move the ragdoll there rigidly before the forces
        # shape its pose. Left to the ray forces alone, the depth — which they barely see — lags
        # a person walking toward the camera by metres, and a ragdoll too far away is stretched
        # out of pose to reach rays it is too small for. The track keeps its own position: the
        # hips the simulation moved within the frame would count the ragdoll's momentum twice.
        hips = hip_centre(joints)
        if track is not None:
            track.predict()
            if self._upright(joints, hips):
                track.update(slot_c @ centres + slot_j @ joints - hips, chosen_dirs, chosen_reliability)
        shift = (self.track if track is None else track).position - hips
        self.ragdoll.translate(shift)
        if len(chosen_slots):
            self._face_travel(hips + shift, joints)
        # The prediction's body centres relative to the hips, placed once per frame: within a
        # frame they follow the hips (the rays decide where the body is), not their small turns.
        # Both sides in the captures' convention (pelvis at the hips), so a ragdoll in the
        # predicted pose feels no force; the per-frame part of the pull is a constant.
        point_matrix = self._point_matrix if self.prediction is not None else None
        point_const = np.zeros((len(self.ragdoll.masses), 3))
        if self.prediction is not None:
            # The pose the last frame described is the one the ragdoll starts this frame in.
            described, frame = self._described
            frame = frame if np.array_equal(described, joints) else None
            offsets = body_centres(align_prediction(self.prediction, joints, self.up, frame) - hips)
            point_const = internal_forces(s.prediction_gain * self.ragdoll.masses[:, None] * offsets, self.ragdoll.masses)
        # Each chosen ray's pull, gain · (p − c), shared by its bodies: one matrix per frame.
        pull_share = share.T * gain[None, :]
        upright, horizontal = self._upright_matrix, self._horizontal

        def forces(centres: np.ndarray, joints: np.ndarray) -> np.ndarray:
            c = slot_c @ centres + slot_j @ joints
            along = np.maximum(np.einsum("ij,ij->i", c, chosen_dirs), 0.0)
            total = pull_share @ (along[:, None] * chosen_dirs - c) + point_const
            if point_matrix is not None:
                total += point_matrix @ joints
            return total + upright @ (joints @ horizontal)

        self.ragdoll.simulate(forces, s.steps)
        return len(chosen_slots)

    def _upright(self, joints: np.ndarray, hips: np.ndarray) -> bool:
        """Whether the trunk (hips → neck) is within ``max_trunk_tilt_deg`` of the vertical.

        A folded or fallen ragdoll (pybullet's spine at its 80° flexion limit within three frames,
        seen on side walks) fits the rays' extent only nearer the camera: the track followed it in,
        through the camera, and the clip's rest read `run`. No walker or runner leans that far, so
        such a pose's rays do not move the track; it coasts, and the forces pull the ragdoll up.
        """
        trunk = joints[JOINT_INDEX["neck"]] - hips
        return float(trunk @ self.up) >= self._upright_cos * float(np.sqrt(trunk @ trunk))

    def _face_travel(self, hips: np.ndarray, joints: np.ndarray) -> None:
        """Turn the ragdoll toward where its hips travel, once they move faster than a stroll.

        Ray forces on single bodies barely twist the ragdoll about the vertical, and a far person's
        narrow ray bundle shows little of their heading, so a ragdoll started facing the camera
        keeps facing it and reproduces a diagonal walk's leg swing as sideways kicks. Walkers and
        runners face the way they go: the smoothed velocity of the hips (m/frame) gives that way.
        """
        s = self.settings
        if self._hips is not None:
            keep = s.travel_smoothing
            self._velocity = keep * self._velocity + (1.0 - keep) * (hips - self._hips)
        self._hips = hips
        horizontal = self._velocity - np.dot(self._velocity, self.up) * self.up
        if not self.ragdoll.turns or np.linalg.norm(horizontal) * s.fps < s.travel_speed:
            return
        forward = heading_frame(joints, self.up)[:, 2]
        angle = travel_turn(forward, horizontal, self.up, np.radians(s.max_turn_deg))
        self.ragdoll.turn(angle, self.up, hips)

    def _choose(
        self, centres: np.ndarray, joints: np.ndarray, directions: np.ndarray, names: list[str],
        reliability: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if len(names) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0)
        points = self._centre_w @ centres + self._joint_w @ joints
        sigma = self.settings.ray_sigma * self.ragdoll.height
        scores = ray_scores(points, SLOTS, directions, names, reliability, sigma, self.settings.swap_sides)
        chosen = choose_rays(scores, self.settings.min_score)
        slots = np.flatnonzero(chosen >= 0)
        return slots, np.asarray(directions)[chosen[slots]], np.asarray(reliability)[chosen[slots]]

    def _predict(self) -> Match | None:
        if self.database is None:
            return None
        _, joints = self.ragdoll.state()
        frame = heading_frame(joints, self.up)
        self._described = (joints, frame)
        self._history.append(pose_descriptor(joints, self.up, frame))
        config = self.database.config
        past = list(self._history)
        padded = [past[0]] * (config.history - len(past)) + past
        query = temporal_descriptor(np.array(padded), config.history, config.temporal, config.temporal_weight)[-1]
        # The speed is the track's: lag-free, and its velocity is only as sure as the rays make it
        # (a far person's depth wanders). A lone first frame has no travel yet: its speed is
        # unknown, not zero (which would read as standing still), so it is matched on the pose
        # alone for the prediction; but that pose is the rest pose the ragdoll was started in, so
        # its label would be `stand` by construction, not by evidence, and none is claimed.
        if self.track.updates < 2:
            self.match = self.database.query(query, k=self.settings.neighbours)[0]
            self.prediction = self.database.next_poses[self.match.index]
            return None
        track, s = self.track, self.settings

        def speed_of(velocity: np.ndarray) -> float:
            return seen_speed(track.position, velocity, self.ragdoll.height, self.up, s.sight_scale)

        speed, spread = speed_and_spread(speed_of, track.velocity, track.covariance[3:, 3:])
        speeds, shares = speed_cells(speed, spread)
        matches = self.database.query(
            np.repeat(query[None], 1 + len(speeds), axis=0), k=s.neighbours, speeds=np.concatenate([[speed], speeds])
        )
        # The label is the best-guess speed's; its score, the share of the speed's spread that
        # keeps it: a still-unsure speed (a frontal runner's first frames) gives a label the
        # filters may outvote with the sure ones after it.
        agree = float(shares @ np.array([m.label == matches[0].label for m in matches[1:]]))
        self.match = replace(matches[0], score=matches[0].score * agree)
        self.prediction = self.database.next_poses[self.match.index]
        return self.match

    @property
    def centre(self) -> np.ndarray:
        """The pelvis body's centre of mass (camera frame)."""
        return self.ragdoll.state()[0][BODY_INDEX["pelvis"]]
