"""The pybullet ragdoll: paper 001's 17 rigid bodies as one Featherstone multibody.

Each body hangs from its parent by a 1–3 DOF joint. pybullet limits only single-axis joints of a
multibody made with ``createMultiBody``, so a 2- or 3-DOF joint is a chain of revolute joints
through massless-in-effect connector links at the same point (as pybullet's own MJCF importer does
for bodies with several hinges); every revolute joint is limited to its range from
:data:`plugins.ragdoll.body.BODY_SPECS`. Gravity is off by default — the paper's ragdoll floats,
held by its rays — and link and joint damping make it settle.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from plugins.ragdoll.backend import ForceField, Placement, body_dimensions, body_inertia
from plugins.ragdoll.body import (
    BODIES,
    BODY_INDEX,
    BODY_SPECS,
    BUILD_ORDER,
    JOINT_BODY,
    JOINT_INDEX,
    body_masses,
)

_CONNECTOR_MASS = 1e-3  # kg: small against the lightest body (a hand, ~0.4 kg)
_CONNECTOR_INERTIA = 1e-6


class PybulletRagdoll:
    """A ragdoll in its own pybullet DIRECT client.

    Parameters
    ----------
    height : float
        Stature in metres; every length scales with it [Winter].
    placement : Placement
        Pelvis position and body axes in the camera frame.
    total_mass : float, optional
        Body mass in kg; by default 70 kg scaled with the cube of ``height`` / 1.75 m.
    timestep : float
        Simulation sub-step in seconds.
    linear_damping, angular_damping : float
        Per-link velocity damping (pybullet's, per second).
    joint_damping : float
        Viscous damping of every joint (N·m·s/rad, scaled by mass).
    gravity : float
        Acceleration along −up (m/s²); 0 floats the ragdoll as in the paper.
    """

    def __init__(
        self,
        height: float,
        placement: Placement,
        *,
        total_mass: float | None = None,
        timestep: float = 1.0 / 240.0,
        linear_damping: float = 10.0,
        angular_damping: float = 10.0,
        joint_damping: float = 0.05,
        gravity: float = 0.0,
    ) -> None:
        self.height = float(height)
        self.turns = True
        mass = total_mass if total_mass is not None else 70.0 * (self.height / 1.75) ** 3
        self.masses = body_masses(mass)
        self.client = p.connect(p.DIRECT)
        c = self.client
        up = placement.axes[:, 1]
        p.setGravity(*(-gravity * up), physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=timestep, numSubSteps=0, physicsClientId=c)
        self._build(placement)
        self._configure(linear_damping, angular_damping, joint_damping)

    def _build(self, placement: Placement) -> None:
        h = self.height
        dims = body_dimensions(h)
        specs = BODY_SPECS
        masses, positions, inertial, parents, axes = [], [], [], [], []
        self._link_of = np.full(len(BODIES), -1, dtype=np.int64)
        self._dof_links: list[int] = []
        self._dof_limits: list[tuple[float, float]] = []
        self._dof_names: list[str] = []
        inertias: dict[int, np.ndarray] = {}
        for b in BUILD_ORDER[1:]:
            spec = specs[b]
            parent = BODY_INDEX[spec.parent]  # type: ignore[index]
            offset = (np.asarray(spec.joint_point) - np.asarray(specs[parent].joint_point)) * h
            parent_link = self._link_of[parent]
            for k, dof in enumerate(spec.dofs):
                last = k == len(spec.dofs) - 1
                link = len(masses)
                masses.append(self.masses[b] if last else _CONNECTOR_MASS)
                positions.append(offset if k == 0 else np.zeros(3))
                inertial.append(
                    (np.asarray(spec.centre) - np.asarray(spec.joint_point)) * h if last else np.zeros(3)
                )
                # pybullet numbers parents from 1; 0 is the base.
                parents.append(int(parent_link) + 1)
                axes.append(dof.axis)
                self._dof_links.append(link)
                self._dof_limits.append((np.radians(dof.lower_deg), np.radians(dof.upper_deg)))
                self._dof_names.append(f"{spec.name}.{dof.motion}")
                if last:
                    inertias[link] = body_inertia(self.masses[b], *dims[b][:2], spec.axis)
                parent_link = link
            self._link_of[b] = parent_link
        pelvis = BODY_INDEX["pelvis"]
        base_offset = (np.asarray(specs[pelvis].centre) - np.asarray(specs[pelvis].joint_point)) * h
        count = len(masses)
        identity = [0.0, 0.0, 0.0, 1.0]
        orientation = Rotation.from_matrix(placement.axes).as_quat()
        self.body = p.createMultiBody(
            baseMass=float(self.masses[pelvis]),
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=-1,
            basePosition=placement.pelvis.tolist(),
            baseOrientation=orientation.tolist(),
            baseInertialFramePosition=base_offset.tolist(),
            linkMasses=[float(m) for m in masses],
            linkCollisionShapeIndices=[-1] * count,
            linkVisualShapeIndices=[-1] * count,
            linkPositions=[list(map(float, x)) for x in positions],
            linkOrientations=[identity] * count,
            linkInertialFramePositions=[list(map(float, x)) for x in inertial],
            linkInertialFrameOrientations=[identity] * count,
            linkParentIndices=parents,
            linkJointTypes=[p.JOINT_REVOLUTE] * count,
            linkJointAxis=[list(a) for a in axes],
            physicsClientId=self.client,
        )
        self._base_inertia = body_inertia(self.masses[pelvis], *dims[pelvis][:2], specs[pelvis].axis)
        self._inertias = inertias
        self._real_links = [int(self._link_of[b]) for b in range(len(BODIES)) if b != pelvis]
        self._real_bodies = np.array([b for b in range(len(BODIES)) if b != pelvis])
        self._joint_body = np.array([BODY_INDEX[JOINT_BODY[n]] if n in JOINT_BODY else -1 for n in JOINT_INDEX])

    def _configure(self, linear_damping: float, angular_damping: float, joint_damping: float) -> None:
        c, body = self.client, self.body
        scale = float(self.masses.sum()) / 70.0
        p.changeDynamics(
            body, -1, linearDamping=linear_damping, angularDamping=angular_damping,
            localInertiaDiagonal=self._base_inertia.tolist(), physicsClientId=c,
        )
        for link, (lower, upper) in zip(self._dof_links, self._dof_limits, strict=True):
            inertia = self._inertias.get(link, np.full(3, _CONNECTOR_INERTIA))
            p.changeDynamics(
                body, link, linearDamping=linear_damping, angularDamping=angular_damping,
                jointDamping=joint_damping * scale, localInertiaDiagonal=inertia.tolist(),
                physicsClientId=c,
            )
            # Limits in a call of their own: pybullet drops them when set with other joint options.
            p.changeDynamics(
                body, link, jointLowerLimit=float(lower), jointUpperLimit=float(upper),
                jointLimitForce=1e4 * scale, physicsClientId=c,
            )
        # Joints are free: switch off the velocity motors pybullet puts on every revolute joint.
        p.setJointMotorControlArray(
            body, self._dof_links, p.VELOCITY_CONTROL, forces=[0.0] * len(self._dof_links),
            physicsClientId=c,
        )

    @property
    def dof_names(self) -> list[str]:
        """``body.motion`` of each revolute joint, in :meth:`joint_angles` order."""
        return list(self._dof_names)

    @property
    def dof_limits(self) -> np.ndarray:
        """(n_dof, 2) lower and upper limit of each revolute joint, radians."""
        return np.array(self._dof_limits)

    def joint_angles(self) -> np.ndarray:
        """The angle of each revolute joint (radians), :attr:`dof_names` order."""
        states = p.getJointStates(self.body, self._dof_links, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def set_joint_angles(self, angles: np.ndarray) -> None:
        """Pose the ragdoll (velocities zeroed); angles in :attr:`dof_names` order."""
        for link, angle in zip(self._dof_links, np.asarray(angles, dtype=np.float64), strict=True):
            p.resetJointState(self.body, link, float(angle), 0.0, physicsClientId=self.client)

    def _read(self, exact: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.client
        states = p.getLinkStates(
            self.body, self._real_links, computeForwardKinematics=int(exact), physicsClientId=c
        )
        base_pos, base_orn = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        centres = np.empty((len(BODIES), 3))
        frames = np.empty((len(BODIES), 3))
        quats = np.empty((len(BODIES), 4))
        pelvis = BODY_INDEX["pelvis"]
        centres[self._real_bodies] = [s[0] for s in states]
        frames[self._real_bodies] = [s[4] for s in states]
        quats[self._real_bodies] = [s[5] for s in states]
        centres[pelvis] = base_pos
        quats[pelvis] = base_orn
        frames[pelvis] = base_pos
        return centres, frames, quats

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        centres, frames, _ = self._read()
        return centres, self._joints(centres, frames)

    def _joints(self, centres: np.ndarray, frames: np.ndarray) -> np.ndarray:
        # A body's link frame sits at its parent joint; the head joint is the head's centre.
        joints = frames[self._joint_body]
        joints[JOINT_INDEX["head"]] = centres[BODY_INDEX["head"]]
        return joints

    def orientations(self) -> np.ndarray:
        return self._read()[2]

    def simulate(self, forces: ForceField, steps: int) -> None:
        c, body = self.client, self.body
        links = self._link_of
        for step in range(steps):
            # Between steps pybullet's cached link transforms lag a step behind; forces may use
            # them, which saves a forward-kinematics pass per step.
            centres, frames, _ = self._read(exact=step == 0)
            force = forces(centres, self._joints(centres, frames))
            for b in np.flatnonzero(np.any(force != 0.0, axis=1)):
                p.applyExternalForce(
                    body, int(links[b]), force[b].tolist(), centres[b].tolist(), p.WORLD_FRAME,
                    physicsClientId=c,
                )
            p.stepSimulation(physicsClientId=c)

    def translate(self, offset: np.ndarray) -> None:
        c = self.client
        position, orientation = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        moved = (np.asarray(position) + np.asarray(offset, dtype=np.float64)).tolist()
        p.resetBasePositionAndOrientation(self.body, moved, orientation, physicsClientId=c)

    def turn(self, angle: float, up: np.ndarray, pivot: np.ndarray) -> None:
        c = self.client
        spin = Rotation.from_rotvec(float(angle) * np.asarray(up, dtype=np.float64) / np.linalg.norm(up))
        position, orientation = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        moved = np.asarray(pivot) + spin.apply(np.asarray(position) - np.asarray(pivot))
        turned = (spin * Rotation.from_quat(orientation)).as_quat()
        p.resetBasePositionAndOrientation(self.body, moved.tolist(), turned.tolist(), physicsClientId=c)

    def close(self) -> None:
        if self.client >= 0:
            p.disconnect(physicsClientId=self.client)
            self.client = -1
