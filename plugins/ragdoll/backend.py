"""What a physics backend offers: a ragdoll sized from a stature, pushed by forces, read as a pose.

A backend simulates in the camera frame (OpenCV axes, metres). Forces are given as a function of
the current state so that a ray force — a spring toward the ray — is re-evaluated every sub-step
rather than held constant over a frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from plugins.ragdoll.body import BODY_SPECS, JOINT_INDEX, rest_joints

ForceField = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``forces(centres (17, 3), joints (15, 3)) -> (17, 3)`` newtons on each body's centre of mass."""

REST_PELVIS = rest_joints()[JOINT_INDEX["pelvis"]]


@dataclass(frozen=True)
class Placement:
    """Where a ragdoll starts: its pelvis joint and its axes (columns: left, up, forward)."""

    pelvis: np.ndarray
    axes: np.ndarray

    def to_camera(self, local: np.ndarray, height: float) -> np.ndarray:
        """Rest-frame points (…, 3; units of stature, floor origin) to camera-frame metres."""
        return self.pelvis + (np.asarray(local) - REST_PELVIS) * height @ self.axes.T


def facing_camera(pelvis: np.ndarray, up: np.ndarray) -> Placement:
    """A placement at ``pelvis`` standing along ``up`` and facing the camera (the origin)."""
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    toward = -np.asarray(pelvis, dtype=np.float64)
    forward = toward - np.dot(toward, u) * u
    norm = np.linalg.norm(forward)
    forward = forward / norm if norm > 1e-9 else np.cross(u, [1.0, 0.0, 0.0])
    left = np.cross(u, forward)
    return Placement(np.asarray(pelvis, dtype=np.float64), np.stack([left, u, forward], axis=1))


class Ragdoll(Protocol):
    """One simulated person. ``height`` in metres, ``masses`` (17,) kg in BODIES order."""

    height: float
    masses: np.ndarray
    turns: bool
    """Whether :meth:`turn` can rotate the ragdoll about the vertical (a planar one cannot)."""

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Body centres of mass (17, 3) and joint positions (15, 3, JOINTS order)."""

    def orientations(self) -> np.ndarray:
        """Body orientations (17, 4) as quaternions (x, y, z, w), rest pose = placement axes."""

    def simulate(self, forces: ForceField, steps: int) -> None:
        """Advance ``steps`` sub-steps, applying ``forces(state)`` at each."""

    def translate(self, offset: np.ndarray) -> None:
        """Move the whole ragdoll rigidly by ``offset`` (3,), keeping its pose and velocities."""

    def turn(self, angle: float, up: np.ndarray, pivot: np.ndarray) -> None:
        """Turn the whole ragdoll rigidly by ``angle`` (radians) about ``up`` through ``pivot``."""

    def close(self) -> None:
        """Release the simulation."""


def capsule_inertia(mass: float, radius: float, length: float) -> np.ndarray:
    """Principal inertia (3,) of a solid cylinder of ``length`` with hemispherical caps along y."""
    r2, h2 = radius * radius, length * length
    across = mass * (3.0 * r2 + h2) / 12.0 + mass * r2 * 0.25
    return np.array([across, 0.5 * mass * r2, across])


def body_dimensions(height: float) -> list[tuple[str, tuple[float, ...]]]:
    """Each body's shape and its dimensions in metres (capsule: radius, length along its axis)."""
    out = []
    for spec in BODY_SPECS:
        if spec.shape == "capsule":
            joint = np.asarray(spec.joint_point)
            centre = np.asarray(spec.centre)
            length = 2.0 * np.linalg.norm(centre - joint) - 2.0 * spec.size[0]
            out.append(("capsule", (spec.size[0] * height, max(length, 0.0) * height)))
        else:
            out.append((spec.shape, tuple(s * height for s in spec.size)))
    return out


def body_inertia(mass: float, shape: str, dims: tuple[float, ...], axis: tuple[float, ...]) -> np.ndarray:
    """Principal inertia (3,) in the rest frame of a capsule, sphere or box body."""
    if shape == "sphere":
        return np.full(3, 0.4 * mass * dims[0] ** 2)
    if shape == "box":
        a, b, c = (2.0 * d for d in dims)
        return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    inertia = capsule_inertia(mass, dims[0], dims[1])
    long_axis = int(np.argmax(np.abs(axis)))
    out = np.full(3, inertia[0])
    out[long_axis] = inertia[1]
    return out
