"""DeepMimic motion files and pybullet's humanoid, which they drive.

A DeepMimic clip (``pybullet_data/data/motions/humanoid3d_*.txt``) is JSON with ``Frames``, each of
44 numbers: duration; root position (3); root rotation (4); chest, neck, right hip rotations (4 each);
right knee angle (1); right ankle, right shoulder rotations (4 each); right elbow angle (1); then the
left hip, knee, ankle, shoulder and elbow likewise. Rotations are scalar-first quaternions relative
to the parent link, y-up; knees and elbows are revolute joints about their link's z axis.

The skeleton is read from ``pybullet_data/humanoid/humanoid.urdf`` scaled by 0.25, the global scaling
pybullet's DeepMimic environment loads it with, so that the forward kinematics here and the URDF
posed in pybullet agree. The humanoid faces +x with its right side towards +z.
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np

from plugins.mocap import quaternion as quat
from plugins.mocap.motion import Motion, Skeleton

URDF_SCALE = 0.25
"""pybullet's DeepMimic environment loads ``humanoid.urdf`` with ``globalScaling=0.25``."""

SKELETON_JOINTS: tuple[str, ...] = (
    "root", "chest", "neck",
    "right_hip", "right_knee", "right_ankle", "right_shoulder", "right_elbow", "right_wrist",
    "left_hip", "left_knee", "left_ankle", "left_shoulder", "left_elbow", "left_wrist",
)
"""The URDF joints the skeleton keeps, parents first (``base``→``root`` is fixed at the origin)."""

FRAME_LAYOUT: tuple[tuple[str, int], ...] = (
    ("chest", 4), ("neck", 4),
    ("right_hip", 4), ("right_knee", 1), ("right_ankle", 4), ("right_shoulder", 4), ("right_elbow", 1),
    ("left_hip", 4), ("left_knee", 1), ("left_ankle", 4), ("left_shoulder", 4), ("left_elbow", 1),
)
"""The joints of a frame after duration, root position and root rotation, and their widths."""

FRAME_WIDTH = 1 + 3 + 4 + sum(width for _, width in FRAME_LAYOUT)

HEAD_CENTRE = np.array([0.0, 0.7, 0.0]) * URDF_SCALE
"""The head is the centre of the neck link's sphere (URDF collision origin), in the neck frame."""

_MARKERS = {
    "head": ("neck", HEAD_CENTRE),
    "neck": ("neck", np.zeros(3)),
    "pelvis": ("root", np.zeros(3)),
    **{
        f"{part}_{side[0]}": (f"{side}_{urdf}", np.zeros(3))
        for side in ("left", "right")
        for part, urdf in (
            ("shoulder", "shoulder"), ("elbow", "elbow"), ("wrist", "wrist"),
            ("hip", "hip"), ("knee", "knee"), ("ankle", "ankle"),
        )
    },
}


def humanoid_urdf_path() -> Path:
    """Path of pybullet's humanoid URDF (shipped in ``pybullet_data``)."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "humanoid" / "humanoid.urdf"


def motions_dir() -> Path:
    """Directory of the DeepMimic clips shipped in ``pybullet_data``."""
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "data" / "motions"


def read_urdf_text(path: str | os.PathLike[str]) -> str:
    """A URDF's XML; pybullet's ``humanoid.urdf`` ends in a NUL byte that strict parsers reject."""
    return Path(path).read_bytes().rstrip(b"\0 \t\r\n").decode()


@lru_cache(maxsize=1)
def humanoid_skeleton() -> Skeleton:
    """The skeleton of pybullet's humanoid at DeepMimic's scale, from its URDF joint origins."""
    root = ET.fromstring(read_urdf_text(humanoid_urdf_path()))
    joints = {}
    for joint in root.iter("joint"):
        origin = joint.find("origin")
        xyz = [0.0, 0.0, 0.0] if origin is None else [float(v) for v in origin.get("xyz", "0 0 0").split()]
        joints[joint.find("child").get("link")] = (joint.find("parent").get("link"), np.array(xyz) * URDF_SCALE)
    parents = []
    offsets = np.zeros((len(SKELETON_JOINTS), 3))
    for i, name in enumerate(SKELETON_JOINTS):
        parent, offset = joints[name]
        parents.append(SKELETON_JOINTS.index(parent) if parent in SKELETON_JOINTS else -1)
        offsets[i] = offset
    markers = {
        design: (SKELETON_JOINTS.index(joint), offset) for design, (joint, offset) in _MARKERS.items()
    }
    return Skeleton(SKELETON_JOINTS, tuple(parents), offsets, markers)


def frames_to_pose(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split DeepMimic frames ``(T, 44)`` into root positions ``(T, 3)`` and rotations ``(T, 15, 4)``.

    Rotations follow :data:`SKELETON_JOINTS`; revolute knee and elbow angles become rotations
    about z, and the fixed wrists the identity.
    """
    frames = np.asarray(frames, dtype=np.float64)
    if frames.ndim != 2 or frames.shape[1] != FRAME_WIDTH:
        raise ValueError(f"a DeepMimic humanoid frame has {FRAME_WIDTH} numbers, not {frames.shape[-1]}")
    count = frames.shape[0]
    rotations = np.zeros((count, len(SKELETON_JOINTS), 4))
    rotations[..., 0] = 1.0
    rotations[:, 0] = frames[:, 4:8]
    column = 8
    for name, width in FRAME_LAYOUT:
        j = SKELETON_JOINTS.index(name)
        if width == 4:
            rotations[:, j] = frames[:, column : column + 4]
        else:
            rotations[:, j] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), frames[:, column])
        column += width
    return frames[:, 1:4].copy(), quat.normalise(rotations)


def load_deepmimic(path: str | os.PathLike[str], *, action: str, name: str | None = None) -> Motion:
    """Load a DeepMimic humanoid clip.

    Parameters
    ----------
    path : path-like
        A JSON file with a ``Frames`` list of 44-number frames.
    action : str
        The clip's action label.
    name : str, optional
        The clip's name (default: the file's stem without ``humanoid3d_``).

    Returns
    -------
    Motion
        ``frame_time`` is the first frame's duration (DeepMimic's clips are uniformly sampled;
        the last frame's duration is often 0); ``loops`` is the file's ``"Loop": "wrap"``.
    """
    data = json.loads(Path(path).read_text())
    frames = np.asarray(data["Frames"], dtype=np.float64)
    root, rotations = frames_to_pose(frames)
    stem = Path(path).stem
    return Motion(
        skeleton=humanoid_skeleton(),
        root_position=root,
        rotations=rotations,
        frame_time=float(frames[0, 0]),
        action=action,
        name=name or stem.removeprefix("humanoid3d_"),
        loops=data.get("Loop", "none") == "wrap",
    )


def pybullet_joint_states(rotations: np.ndarray) -> dict[str, list[float]]:
    """One frame's rotations ``(15, 4)`` as pybullet joint targets, by URDF joint name.

    Spherical joints take quaternions ``[x, y, z, w]``; revolute ones an angle about z. This is
    what ``resetJointStateMultiDof`` expects for each joint.
    """
    states: dict[str, list[float]] = {}
    for name, width in FRAME_LAYOUT:
        q = rotations[SKELETON_JOINTS.index(name)]
        if width == 4:
            states[name] = [q[1], q[2], q[3], q[0]]
        else:
            states[name] = [2.0 * np.arctan2(q[3], q[0])]
    return states
