"""The pymunk ragdoll: the same 17 bodies, flattened into the image plane — the cheap backend.

The ragdoll lives in a plane parallel to the image at the person's depth, in either the frontal
plane (the person faces the camera) or the sagittal plane (the person walks across the image, as
in the paper's PETS sequence). Each joint keeps only the degree of freedom whose axis is normal to
that plane, with its range from :data:`plugins.ragdoll.body.BODY_SPECS`
(:class:`pymunk.PivotJoint` + :class:`pymunk.RotaryLimitJoint`); the other DOFs are locked. Forces
are 2D: the in-plane part of the 3D forces the controller computes. The camera is taken as upright
(image y is world down).
"""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch
from scipy.spatial.transform import Rotation

from plugins.ragdoll.backend import ForceField, Placement, body_dimensions, body_inertia
from plugins.ragdoll.body import (
    BODIES,
    BODY_INDEX,
    BODY_SPECS,
    JOINT_BODY,
    JOINT_INDEX,
    body_masses,
    rest_joints,
)

_UP = np.array([0.0, -1.0, 0.0])
_ANGLE_POSITION = pymunk.batch.BodyFields.ANGLE | pymunk.batch.BodyFields.POSITION
_FLIP_Y = np.array([1.0, -1.0])  # camera (x, y) ↔ pymunk (x, y): image y down, pymunk y up
_NORMAL = np.array([0.0, 0.0, -1.0])  # pymunk's +angle (x → −y, counter-clockwise) turns about −z


def planar_axes(plane: str, facing: int = 1) -> np.ndarray:
    """Body axes (columns: left, up, forward) in the camera frame for a planar ragdoll.

    ``plane="frontal"``: facing the camera. ``plane="sagittal"``: seen from the side, facing image
    right (``facing=1``) or left (``facing=-1``).
    """
    if plane == "frontal":
        left, forward = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
    elif plane == "sagittal":
        forward = np.array([float(np.sign(facing) or 1.0), 0.0, 0.0])
        left = np.cross(_UP, forward)
    else:
        raise ValueError(f"plane must be 'frontal' or 'sagittal', not '{plane}'")
    return np.stack([left, _UP, forward], axis=1)


def planar_limits(axes: np.ndarray) -> np.ndarray:
    """(17, 2) in-plane range (radians) of each body's rotation relative to its parent.

    A DOF counts when its axis, carried to the camera frame by ``axes``, is normal to the image;
    its sign follows from pymunk's counter-clockwise angles. Bodies without such a DOF are locked.
    """
    out = np.zeros((len(BODIES), 2))
    for b, spec in enumerate(BODY_SPECS):
        for dof in spec.dofs:
            s = float(np.dot(axes @ np.asarray(dof.axis), _NORMAL))
            if abs(s) > 0.5:
                out[b] = np.sort(np.radians([dof.lower_deg, dof.upper_deg]) * np.sign(s))
    return out


def camera_map(carrier: np.ndarray, offsets: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """``M`` (3 (B + J), 3 B + 2 B + 1): camera-frame body centres and joints from a planar state.

    ``M @ [angle_b, x_b, y_b for each body, cos angle_b…, sin angle_b…, 1]`` is the body centres
    (B, 3) then the joints (J, 3), flattened: each joint is its carrier body's centre plus its
    pymunk-frame ``offsets`` (J, 2) turned by that body's angle, ``depth`` (B + J,) the points'
    (fixed) depths. The state enters linearly once its angles' cosines and sines are known.
    """
    bodies = len(depth) - len(carrier)
    out = np.zeros((3 * len(depth), 5 * bodies + 1))
    cos, sin = 3 * bodies, 4 * bodies
    for b in range(bodies):
        out[3 * b, 3 * b + 1] = 1.0
        out[3 * b + 1, 3 * b + 2] = -1.0  # camera y is pymunk's −y
    for j, (b, (ox, oy)) in enumerate(zip(carrier, offsets, strict=True)):
        row = 3 * (bodies + j)
        out[row, [3 * b + 1, cos + b, sin + b]] = (1.0, ox, -oy)
        out[row + 1, [3 * b + 2, sin + b, cos + b]] = (-1.0, -ox, -oy)
    out[2::3, -1] = depth
    return out


class PymunkRagdoll:
    """A planar ragdoll in its own :class:`pymunk.Space`, simulated in camera-frame metres.

    Parameters
    ----------
    height : float
        Stature in metres.
    pelvis : (3,) array
        Pelvis joint in the camera frame; its depth is the plane's.
    plane, facing : see :func:`planar_axes`.
    total_mass : float, optional
        70 kg scaled with the cube of ``height`` / 1.75 m by default.
    timestep : float
        Sub-step in seconds.
    damping : float
        Velocity decay rate (1/s): pymunk keeps ``exp(−damping)`` of a velocity per second. The
        default damps the ray springs (≈ 30 rad/s) near critically.
    iterations : int
        pymunk's constraint-solver iterations.
    """

    def __init__(
        self,
        height: float,
        pelvis: np.ndarray,
        *,
        plane: str = "sagittal",
        facing: int = 1,
        total_mass: float | None = None,
        timestep: float = 1.0 / 120.0,
        damping: float = 40.0,
        iterations: int = 10,
    ) -> None:
        self.height = float(height)
        # Its plane is fixed (``plane``, ``facing``): a turn about the vertical would leave it.
        self.turns = False
        mass = total_mass if total_mass is not None else 70.0 * (self.height / 1.75) ** 3
        self.masses = body_masses(mass)
        self.timestep = timestep
        self.axes = planar_axes(plane, facing)
        self.placement = Placement(np.asarray(pelvis, dtype=np.float64), self.axes)
        self.space = pymunk.Space()
        self.space.iterations = iterations
        self.space.damping = float(np.exp(-damping))
        self._read = pymunk.batch.Buffer()
        # Written in place and handed to pymunk once: a sub-step fills it rather than exporting
        # a new buffer (pymunk keeps its storage exported, and only its elements may change).
        self._force = np.zeros((len(BODIES), 2))
        self._force_write = pymunk.batch.Buffer()
        self._force_write.set_float_buf(self._force)
        self._moved = np.zeros((len(BODIES), 2))
        self._moved_write = pymunk.batch.Buffer()
        self._moved_write.set_float_buf(self._moved)
        self._build()

    def _build(self) -> None:
        h = self.height
        rest_centres = self.placement.to_camera(np.array([s.centre for s in BODY_SPECS]), h)
        rest_points = self.placement.to_camera(np.array([s.joint_point for s in BODY_SPECS]), h)
        joints = self.placement.to_camera(rest_joints(), h)
        dims = body_dimensions(h)
        normal_local = self.axes.T @ np.array([0.0, 0.0, 1.0])
        self.bodies: list[pymunk.Body] = []
        for b, spec in enumerate(BODY_SPECS):
            inertia = body_inertia(self.masses[b], *dims[b][:2], spec.axis)
            body = pymunk.Body(float(self.masses[b]), float(np.sum(inertia * normal_local**2)))
            body.position = (float(rest_centres[b, 0]), float(-rest_centres[b, 1]))
            self.bodies.append(body)
        self.space.add(*self.bodies)
        limits = planar_limits(self.axes)
        for b, spec in enumerate(BODY_SPECS):
            if spec.parent is None:
                continue
            parent = self.bodies[BODY_INDEX[spec.parent]]
            pivot = (float(rest_points[b, 0]), float(-rest_points[b, 1]))
            hinge = pymunk.PivotJoint(parent, self.bodies[b], pivot)
            limit = pymunk.RotaryLimitJoint(parent, self.bodies[b], float(limits[b, 0]), float(limits[b, 1]))
            hinge.collide_bodies = limit.collide_bodies = False
            self.space.add(hinge, limit)
        self.limits = limits
        # Joints as offsets from the centre of the body that carries them (head: the head itself).
        carrier = [BODY_INDEX[JOINT_BODY[n]] if n in JOINT_BODY else BODY_INDEX["head"] for n in JOINT_INDEX]
        offsets = (joints - rest_centres[carrier])[:, :2] * _FLIP_Y
        self._camera_map = camera_map(np.array(carrier), offsets, np.concatenate([rest_centres, joints])[:, 2])
        # The map's input, filled in place by each read; views of its parts, made once.
        n = len(BODIES)
        self._features = np.zeros(self._camera_map.shape[1])
        self._features[-1] = 1.0
        self._packed_features = self._features[: 3 * n]
        self._cos_features = self._features[3 * n : 4 * n]
        self._sin_features = self._features[4 * n : 5 * n]
        self._depths = self._camera_map[2::3, -1]

    def _read_packed(self) -> np.ndarray:
        """(17, 3) angle, x, y of each body (pymunk's frame) in the space's body order, which is
        ``self.bodies``': a view of the read buffer, valid until the next read.

        One batched read, as reading the bodies a property at a time was most of a frame's cost;
        the buffer is reused (cleared: pymunk appends)."""
        self._read.clear()
        pymunk.batch.get_space_bodies(self.space, _ANGLE_POSITION, self._read)
        return np.frombuffer(self._read.float_buf(), dtype=np.float64).reshape(-1, 3)

    def _planar(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (17, 2) and angles (17,) in pymunk's frame, copied out of the read buffer."""
        packed = self._read_packed().copy()
        return packed[:, 1:], packed[:, 0]

    def relative_angles(self) -> np.ndarray:
        """(17,) each body's angle relative to its parent (0 for the pelvis), radians."""
        _, angles = self._planar()
        parents = [BODY_INDEX[s.parent] if s.parent else b for b, s in enumerate(BODY_SPECS)]
        return angles - angles[parents]

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        # One product of :func:`camera_map` gives every point: per sub-step, numpy's per-call
        # cost is the cost, so the read goes straight into the map's input.
        packed = self._read_packed()
        np.copyto(self._packed_features, packed.ravel())
        angle = packed[:, 0]
        np.cos(angle, out=self._cos_features)
        np.sin(angle, out=self._sin_features)
        points = (self._camera_map @ self._features).reshape(-1, 3)
        return points[: len(packed)], points[len(packed) :]

    def orientations(self) -> np.ndarray:
        _, angles = self._planar()
        spin = Rotation.from_rotvec(angles[:, None] * _NORMAL[None, :])
        return (spin * Rotation.from_matrix(self.axes)).as_quat()

    def simulate(self, forces: ForceField, steps: int) -> None:
        for _ in range(steps):
            centres, joints = self.state()
            # The in-plane part, image y up: pymunk's y is the camera's −y.
            np.multiply(forces(centres, joints)[:, :2], _FLIP_Y, out=self._force)
            pymunk.batch.set_space_bodies(self.space, pymunk.batch.BodyFields.FORCE, self._force_write)
            self.space.step(self.timestep)

    def translate(self, offset: np.ndarray) -> None:
        np.add(self._read_packed()[:, 1:], np.asarray(offset, dtype=np.float64)[:2] * _FLIP_Y, out=self._moved)
        pymunk.batch.set_space_bodies(self.space, pymunk.batch.BodyFields.POSITION, self._moved_write)
        # Depth is not simulated: the plane itself moves.
        self._depths += float(offset[2])

    def turn(self, angle: float, up: np.ndarray, pivot: np.ndarray) -> None:
        raise NotImplementedError("a planar ragdoll stays in its plane and cannot turn about the vertical")

    def close(self) -> None:
        self.space.remove(*self.space.constraints, *self.space.bodies)
