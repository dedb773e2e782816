"""One representation of a motion-capture clip, whatever file it came from.

A :class:`Skeleton` is a tree of joints, each with a fixed offset from its parent (in the parent's
frame) and a per-frame rotation relative to its parent; a :class:`Motion` is a skeleton plus the
per-frame root position and joint rotations, the frame time and the clip's action label. Forward
kinematics turns it into the design's 15 joints (``plugins.messages.JOINTS``), world y-up metres,
through *markers*: a design joint is a point fixed in one skeleton joint's frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from plugins.messages import JOINTS
from plugins.mocap import quaternion as quat


@dataclass(frozen=True)
class Skeleton:
    """A kinematic tree.

    Attributes
    ----------
    names : tuple of str
        Joint names; joint 0 is the root.
    parents : tuple of int
        Index of each joint's parent (``-1`` for the root); a parent precedes its children.
    offsets : ndarray, shape (J, 3)
        Position of each joint's origin in its parent's frame, metres (the root's is ignored).
    markers : dict
        Design joint name → ``(skeleton joint index, offset (3,) in that joint's frame)``; every
        name of ``JOINTS`` must be present.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    markers: dict[str, tuple[int, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.names) != len(self.parents) or self.offsets.shape != (len(self.names), 3):
            raise ValueError("a skeleton needs one name, parent and offset per joint")
        if any(p >= i for i, p in enumerate(self.parents)):
            raise ValueError("every joint's parent must come before it")
        missing = [name for name in JOINTS if name not in self.markers]
        if missing:
            raise ValueError(f"skeleton has no marker for {', '.join(missing)}")

    def index(self, name: str) -> int:
        return self.names.index(name)


def forward_kinematics(
    skeleton: Skeleton, root_position: np.ndarray, rotations: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World positions and orientations of every skeleton joint, every frame.

    Parameters
    ----------
    skeleton : Skeleton
    root_position : ndarray, shape (T, 3)
        World position of the root joint's origin.
    rotations : ndarray, shape (T, J, 4)
        Each joint's rotation relative to its parent (the root's relative to the world),
        unit quaternions, scalar first.

    Returns
    -------
    positions : ndarray, shape (T, J, 3)
        ``p_j = p_parent + R_parent · offset_j``.
    orientations : ndarray, shape (T, J, 4)
        ``R_j = R_parent ⊗ r_j``.
    """
    frames, joints = rotations.shape[:2]
    positions = np.empty((frames, joints, 3))
    orientations = np.empty((frames, joints, 4))
    for j, parent in enumerate(skeleton.parents):
        if parent < 0:
            positions[:, j] = root_position
            orientations[:, j] = rotations[:, j]
        else:
            positions[:, j] = positions[:, parent] + quat.rotate(
                orientations[:, parent], skeleton.offsets[j]
            )
            orientations[:, j] = quat.multiply(orientations[:, parent], rotations[:, j])
    return positions, orientations


def marker_positions(
    skeleton: Skeleton, positions: np.ndarray, orientations: np.ndarray
) -> np.ndarray:
    """The design's joints ``(T, 15, 3)`` in ``JOINTS`` order from a forward-kinematics result."""
    out = np.empty((positions.shape[0], len(JOINTS), 3))
    for k, name in enumerate(JOINTS):
        joint, offset = skeleton.markers[name]
        out[:, k] = positions[:, joint] + quat.rotate(orientations[:, joint], offset)
    return out


@dataclass(frozen=True)
class Motion:
    """A motion-capture clip.

    Attributes
    ----------
    skeleton : Skeleton
    root_position : ndarray, shape (T, 3)
        World position of the root, y-up metres.
    rotations : ndarray, shape (T, J, 4)
        Joint rotations relative to their parents (scalar-first unit quaternions).
    frame_time : float
        Seconds between frames.
    action : str
        The clip's action label (``walk``, ``run``, ``stand``, ...).
    name : str
        The clip's name.
    loops : bool
        Whether the last frame leads back into the first (a locomotion cycle), so the clip
        may be repeated with its root carried forward (see :meth:`extended`).
    """

    skeleton: Skeleton
    root_position: np.ndarray
    rotations: np.ndarray
    frame_time: float
    action: str
    name: str = ""
    loops: bool = False

    def __post_init__(self) -> None:
        frames = self.root_position.shape[0]
        if self.rotations.shape != (frames, len(self.skeleton.names), 4):
            raise ValueError(
                f"motion '{self.name}': rotations of shape {self.rotations.shape} do not match "
                f"{frames} frames of a {len(self.skeleton.names)}-joint skeleton"
            )
        if not self.frame_time > 0:
            raise ValueError(f"motion '{self.name}': frame time must be positive")

    def __len__(self) -> int:
        return int(self.root_position.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        return (len(self) - 1) * self.frame_time

    def skeleton_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions ``(T, J, 3)`` and orientations ``(T, J, 4)`` of every skeleton joint."""
        return forward_kinematics(self.skeleton, self.root_position, self.rotations)

    def joint_positions(self) -> np.ndarray:
        """The design's 15 joints, ``(T, 15, 3)`` in ``JOINTS`` order, world y-up metres."""
        return marker_positions(self.skeleton, *self.skeleton_pose())

    def slice(self, start: int, stop: int | None = None) -> Motion:
        """Frames ``start:stop`` of this clip."""
        return replace(
            self,
            root_position=self.root_position[start:stop],
            rotations=self.rotations[start:stop],
        )

    def resample(self, fps: float) -> Motion:
        """This clip at ``fps`` frames per second over the same duration.

        Root positions are interpolated linearly and joint rotations by slerp between the two
        nearest source frames.
        """
        if not fps > 0:
            raise ValueError("fps must be positive")
        frames = int(np.floor(self.duration * fps + 1e-9)) + 1
        source = np.arange(frames) / fps / self.frame_time
        lower = np.minimum(np.floor(source).astype(int), len(self) - 1)
        upper = np.minimum(lower + 1, len(self) - 1)
        fraction = source - lower
        root = (1.0 - fraction[:, None]) * self.root_position[lower] + fraction[
            :, None
        ] * self.root_position[upper]
        rotations = quat.slerp(
            self.rotations[lower], self.rotations[upper], np.broadcast_to(
                fraction[:, None], (frames, self.rotations.shape[1])
            )
        )
        return replace(self, root_position=root, rotations=rotations, frame_time=1.0 / fps)

    def held(
        self, frame: int, frames: int, *, frame_time: float, name: str, action: str
    ) -> Motion:
        """A clip that holds this clip's frame ``frame`` for ``frames`` frames of ``frame_time``."""
        return replace(
            self,
            frame_time=frame_time,
            loops=False,
            root_position=np.repeat(self.root_position[frame : frame + 1], frames, axis=0),
            rotations=np.repeat(self.rotations[frame : frame + 1], frames, axis=0),
            name=name,
            action=action,
        )

    def extended(self, frames: int) -> Motion:
        """This clip lengthened (or cut) to exactly ``frames`` frames.

        A looping clip repeats its cycle (frames ``0 … T−2``; the last frame is the next cycle's
        first): each repetition is turned about the vertical by the cycle's change of heading and
        moved horizontally by its displacement, so a walk keeps walking. A clip that does not
        loop holds its last frame.
        """
        if frames <= len(self):
            return self.slice(0, frames)
        if not self.loops or len(self) < 2:
            pad = frames - len(self)
            return replace(
                self,
                root_position=np.concatenate(
                    [self.root_position, np.repeat(self.root_position[-1:], pad, axis=0)]
                ),
                rotations=np.concatenate(
                    [self.rotations, np.repeat(self.rotations[-1:], pad, axis=0)]
                ),
            )
        period = len(self) - 1
        yaw = _yaw(self.rotations[-1, 0]) - _yaw(self.rotations[0, 0])
        turn = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), yaw)
        step = self.root_position[-1] - self.root_position[0]
        step[1] = 0.0
        roots, rotations = [], []
        origin = self.root_position[0] * np.array([1.0, 0.0, 1.0])
        offset = np.zeros(3)
        spin = np.array([1.0, 0.0, 0.0, 0.0])
        for _ in range(-(-frames // period)):
            local = self.root_position[:period] - origin
            roots.append(origin + offset + quat.rotate(spin, local))
            cycle = self.rotations[:period].copy()
            cycle[:, 0] = quat.multiply(spin, cycle[:, 0])
            rotations.append(cycle)
            offset = offset + quat.rotate(spin, step)
            spin = quat.multiply(turn, spin)
        return replace(
            self,
            root_position=np.concatenate(roots)[:frames],
            rotations=quat.normalise(np.concatenate(rotations)[:frames]),
        )

    def heading(self) -> np.ndarray:
        """Per frame, the horizontal unit vector ``(T, 3)`` the body faces (its pelvis forward).

        Forward is perpendicular to the line from the right hip to the left hip, in the
        ground plane, pointing where ``left × up`` says (a right-handed, y-up world).
        """
        joints = self.joint_positions()
        left = joints[:, JOINTS.index("hip_l")] - joints[:, JOINTS.index("hip_r")]
        forward = np.cross(left, np.array([0.0, 1.0, 0.0]))
        forward[:, 1] = 0.0
        norm = np.linalg.norm(forward, axis=1, keepdims=True)
        return forward / np.where(norm > 1e-9, norm, 1.0)


def _yaw(q: np.ndarray) -> float:
    """The rotation about the vertical (y) of a root orientation: the heading of its local +x."""
    forward = quat.rotate(q, np.array([1.0, 0.0, 0.0]))
    return float(np.arctan2(-forward[2], forward[0]))
