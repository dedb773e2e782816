"""Where the ragdoll is: a constant-velocity Kalman filter on its rigid position, measured by rays.

Paper 001's ray forces place the ragdoll as well as shape it, but a camera fixes a person across
its rays to the pixel and along them only through their apparent size, so the depth the forces
(or a damped rigid fit of the ragdoll to its rays) give lags a person walking toward the camera.
A damped follower without a velocity reads a frontal run's first half-second as a walk
(notes/paper001.md, round 4). A Kalman filter with a velocity state follows a steady approach
without lag, and weighs each frame's rays by how well they fix each direction: sharp sideways,
weak in depth — the weaker the smaller and the noisier the person looks.

The measurement is the ray bundle as a Gaussian on the hips' position (Bar-Shalom, Li &
Kirubarajan, *Estimation with Applications to Tracking and Navigation*, 2001: ch. 6, the
discretised continuous white-noise acceleration model; ch. 7, the update in information form):
ray ``s`` with unit direction ``d_s`` asks that the ragdoll's anchor ``c_s`` — given relative to
the hips — lie on the ray, ``P_s (c_s + x) = 0`` with ``P_s = I − d_s d_sᵀ``, to within a
perpendicular noise of variance ``σ_s² = (angle · depth_s)² + misfit²``: the hint's pixel noise
at the ray's depth, plus how far the ragdoll's own pose is from fitting the rays at all. The
speed the label needs is then the track's velocity, which is only as sure as the rays make it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrackSettings:
    """Noise model of :class:`RigidTrack` (metres, seconds, radians)."""

    accel: float = 1.0
    """Std of the white acceleration (m/s² per √Hz): how fast a person changes their velocity."""
    speed: float = 9.0
    """Std of the velocity at first sight (m/s): unknown, up to a sprint. The prior's mean is
    rest, so a tighter one holds a far runner's first frames' speed at a walk; a looser one lets
    noise in the depth of far pedestrians read as running (notes/paper001.md, round 6: 6, 9, 12)."""
    depth_share: float = 0.15
    """Std of the first position, as a share of its distance (the box-height depth's error)."""
    angle: float = 0.005
    """Std of a hint's position across its ray, radians (pixels / focal length)."""


def bundle_information(
    points: np.ndarray, directions: np.ndarray, reliability: np.ndarray, angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """The rays' Gaussian on a rigid shift ``x`` of ``points``: information ``J`` (3, 3) and ``g``.

    ``J x = g`` is the least-squares shift that brings ``points`` (S, 3) onto their rays (S, 3,
    unit); ray ``s`` weighs ``reliability_s / σ_s²`` (a detector's reliability as the share of
    its parts that are where they say). ``σ_s²`` is ``(angle · depth_s)²`` plus the mean squared
    misfit per axis left after the best shift (reliability-weighted, with the 2S − 3 degrees of
    freedom it leaves): how far the ragdoll's pose is from fitting the rays at all. ``J`` may be
    singular (a single ray says nothing along itself); :meth:`RigidTrack.update` never inverts it.

    Examples
    --------
    >>> rays = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]])
    >>> J, g = bundle_information(np.array([[0.0, 1.0, 4.0], [3.0, 1.0, 4.0]]), rays, np.ones(2), 0.01)
    >>> np.linalg.solve(J, g).round(6) + 0.0
    array([ 0., -1.,  0.])
    """
    c = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(reliability, dtype=np.float64).reshape(-1)
    share = r / max(float(r.sum()), 1e-12)
    # Σ w P_s and Σ w P_s c_s with P_s = I − d_s d_sᵀ, written out: no S × 3 × 3 stack per frame.
    along = np.sum(d * c, axis=1)
    lhs = share.sum() * np.eye(3) - (d * share[:, None]).T @ d
    rhs = (share * along) @ d - share @ c
    # A tiny ridge: one ray leaves its own direction free, where the best shift is then 0.
    best = np.linalg.solve(lhs + 1e-9 * np.eye(3), rhs)
    placed = c + best
    depth = np.maximum(np.sum(placed * d, axis=1), 0.0)
    residual = placed - depth[:, None] * d
    # Per axis across the ray (a residual has two), unbiased for the three the shift took.
    misfit = float(share @ np.sum(residual**2, axis=1)) * len(c) / max(2 * len(c) - 3, 1)
    weight = r / ((angle * depth) ** 2 + misfit + 1e-12)
    info = weight.sum() * np.eye(3) - (d * weight[:, None]).T @ d
    return info, (weight * along) @ d - weight @ c


class RigidTrack:
    """The hips' position and velocity (camera frame) with their covariance (6, 6).

    Parameters
    ----------
    position : (3,) array
        Where the person is first seen (from the box height: :func:`rays.initial_pelvis`).
    dt : float
        Seconds per frame.
    settings : TrackSettings
    """

    def __init__(self, position: np.ndarray, dt: float, settings: TrackSettings = TrackSettings()) -> None:
        self.state = np.concatenate([np.asarray(position, dtype=np.float64), np.zeros(3)])
        spread = settings.depth_share * float(np.linalg.norm(position))
        self.covariance = np.diag([spread**2] * 3 + [settings.speed**2] * 3)
        self.settings = settings
        self.updates = 0
        """Frames that brought rays; with fewer than two the velocity is still the prior's."""
        eye = np.eye(3)
        self._transition = np.block([[eye, dt * eye], [np.zeros((3, 3)), eye]])
        q = settings.accel**2
        self._process = q * np.block([[dt**3 / 3 * eye, dt**2 / 2 * eye], [dt**2 / 2 * eye, dt * eye]])

    @property
    def position(self) -> np.ndarray:
        return self.state[:3]

    @property
    def velocity(self) -> np.ndarray:
        """Metres per second."""
        return self.state[3:]

    def predict(self) -> None:
        """One frame ahead at constant velocity."""
        self.state = self._transition @ self.state
        self.covariance = self._transition @ self.covariance @ self._transition.T + self._process

    def update(self, offsets: np.ndarray, directions: np.ndarray, reliability: np.ndarray) -> None:
        """Fuse a frame's rays; ``offsets`` (S, 3) are the ragdoll's anchors relative to its hips."""
        if len(offsets) == 0:
            return
        self.updates += 1
        info, target = bundle_information(offsets, directions, reliability, self.settings.angle)
        # The information-form update (Λ += Hᵀ J H, η += Hᵀ g) as a Kalman gain, which needs
        # neither J⁻¹ (J may be singular) nor a 6 × 6 inverse: K = P Hᵀ (J H P Hᵀ + I)⁻¹ J.
        p = self.covariance
        cross = p[:, :3]
        solved = np.linalg.solve(
            info @ cross[:3] + np.eye(3), np.column_stack([target - info @ self.state[:3], info @ cross.T])
        )
        self.state = self.state + cross @ solved[:, 0]
        updated = p - cross @ solved[:, 1:]
        self.covariance = 0.5 * (updated + updated.T)  # rounding would slowly break the symmetry
