"""Biovision BVH files: a joint hierarchy with offsets and channels, then one line of values a frame.

Rotation channels compose in the order they are listed, about the joint's moving axes
(``Zrotation Xrotation Yrotation`` is ``R = Rz·Rx·Ry``); position channels, where a joint has
them, replace its offset. End sites become channel-less joints named ``<parent>_end``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from plugins.messages import JOINTS
from plugins.mocap import quaternion as quat
from plugins.mocap.motion import Motion, Skeleton

NAME_CANDIDATES: dict[str, tuple[str, ...]] = {
    "pelvis": ("hips", "hip", "pelvis", "root"),
    "neck": ("neck", "neck1", "lowerneck"),
    "head": ("head",),
    **{
        f"{joint}_{side[0]}": tuple(f"{prefix}{name}" for prefix in (side, side[0]) for name in names)
        for side in ("left", "right")
        for joint, names in (
            ("hip", ("upleg", "hip", "thigh", "femur", "upperleg")),
            ("knee", ("leg", "knee", "lowleg", "shin", "tibia", "lowerleg")),
            ("ankle", ("foot", "ankle")),
            ("shoulder", ("arm", "uparm", "humerus", "upperarm", "shoulder")),
            ("elbow", ("forearm", "elbow", "lowarm", "radius", "lowerarm")),
            ("wrist", ("hand", "wrist")),
        )
    },
}
"""Per design joint, the BVH joint names (lower case, without separators) that are it, best first.

``LeftShoulder`` is the clavicle in the common CMU/Mixamo naming, so ``LeftArm`` wins."""

_CHANNEL_AXIS = {"xrotation": "x", "yrotation": "y", "zrotation": "z"}
_POSITION_AXIS = {"xposition": 0, "yposition": 1, "zposition": 2}


def _plain(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower().split(":")[-1])


def load_bvh(
    path: str | os.PathLike[str],
    *,
    action: str,
    scale: float = 0.01,
    joint_map: dict[str, str] | None = None,
    name: str | None = None,
) -> Motion:
    """Load a BVH file.

    Parameters
    ----------
    path : path-like
    action : str
        The clip's action label.
    scale : float
        Metres per file unit (default 0.01: centimetres, the common BVH unit).
    joint_map : dict, optional
        Design joint name → BVH joint name, for names :data:`NAME_CANDIDATES` does not know.
        ``head`` is the midpoint of the head joint and its end site when it has one (the
        centre of the head), else the head joint itself.
    name : str, optional
        The clip's name (default: the file's stem).

    Raises
    ------
    ValueError
        When the file is not BVH, its frames do not match its channels, or a design joint has
        no BVH joint.
    """
    path = Path(path)
    tokens = path.read_text().split()
    if not tokens or tokens[0].upper() != "HIERARCHY":
        raise ValueError(f"'{path}' is not a BVH file (no HIERARCHY)")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    stack: list[int] = []
    i = 1
    try:
        while tokens[i].upper() != "MOTION":
            word = tokens[i].upper()
            if word in ("ROOT", "JOINT"):
                names.append(tokens[i + 1])
                parents.append(stack[-1] if stack else -1)
                offsets.append([0.0, 0.0, 0.0])
                channels.append([])
                i += 2
            elif word == "END":
                names.append(f"{names[stack[-1]]}_end")
                parents.append(stack[-1])
                offsets.append([0.0, 0.0, 0.0])
                channels.append([])
                i += 2
            elif word == "{":
                stack.append(len(names) - 1)
                i += 1
            elif word == "}":
                stack.pop()
                i += 1
            elif word == "OFFSET":
                offsets[-1] = [float(v) for v in tokens[i + 1 : i + 4]]
                i += 4
            elif word == "CHANNELS":
                count = int(tokens[i + 1])
                channels[-1] = [c.lower() for c in tokens[i + 2 : i + 2 + count]]
                i += 2 + count
            else:
                raise ValueError(f"unexpected '{tokens[i]}' in the hierarchy")
        frame_count = int(tokens[i + 2])
        frame_time = float(tokens[i + 5])
        values = np.asarray(tokens[i + 6 :], dtype=np.float64)
    except (IndexError, ValueError) as error:
        raise ValueError(f"'{path}' is not a readable BVH file: {error}") from error
    width = sum(len(c) for c in channels)
    if values.size != frame_count * width:
        raise ValueError(
            f"'{path}': {values.size} motion values for {frame_count} frames of {width} channels"
        )
    values = values.reshape(frame_count, width)
    offsets_m = np.asarray(offsets) * scale
    rotations = np.zeros((frame_count, len(names), 4))
    rotations[..., 0] = 1.0
    positions = np.broadcast_to(offsets_m, (frame_count, len(names), 3)).copy()
    column = 0
    for j, joint_channels in enumerate(channels):
        order = "".join(_CHANNEL_AXIS[c] for c in joint_channels if c in _CHANNEL_AXIS)
        rotation_columns = [column + k for k, c in enumerate(joint_channels) if c in _CHANNEL_AXIS]
        if order:
            rotations[:, j] = quat.from_euler(np.deg2rad(values[:, rotation_columns]), order)
        for k, c in enumerate(joint_channels):
            if c in _POSITION_AXIS:
                positions[:, j, _POSITION_AXIS[c]] = values[:, column + k] * scale
        column += len(joint_channels)
    moving_offsets = [j for j, c in enumerate(channels) if parents[j] >= 0 and any(
        ch in _POSITION_AXIS for ch in c
    )]
    if moving_offsets:
        raise ValueError(
            f"'{path}': joint '{names[moving_offsets[0]]}' has position channels; only the root may"
        )
    markers = _markers(names, parents, offsets_m, joint_map or {}, path)
    return Motion(
        skeleton=Skeleton(tuple(names), tuple(parents), offsets_m, markers),
        root_position=positions[:, 0],
        rotations=quat.normalise(rotations),
        frame_time=frame_time,
        action=action,
        name=name or path.stem,
    )


def _markers(
    names: list[str],
    parents: list[int],
    offsets: np.ndarray,
    joint_map: dict[str, str],
    path: Path,
) -> dict[str, tuple[int, np.ndarray]]:
    plain = {_plain(n): j for j, n in enumerate(names)}
    markers: dict[str, tuple[int, np.ndarray]] = {}
    for design in JOINTS:
        if design in joint_map:
            if joint_map[design] not in names:
                raise ValueError(f"'{path}' has no joint '{joint_map[design]}' for {design}")
            joint = names.index(joint_map[design])
        else:
            found = [plain[c] for c in NAME_CANDIDATES[design] if c in plain]
            if not found:
                raise ValueError(f"'{path}': no joint for {design}; pass joint_map")
            joint = found[0]
        offset = np.zeros(3)
        if design == "head":
            ends = [j for j, p in enumerate(parents) if p == joint and names[j].endswith("_end")]
            if ends:
                offset = offsets[ends[0]] / 2.0
        markers[design] = (joint, offset)
    return markers
