"""The motion-capture library: one :class:`Motion` for DeepMimic, BVH and ASF/AMC clips.

Other plugins import this package's exports (``load_clip``, ``clip_names``, ``Motion``); it registers
no node types of its own.

>>> from plugins.mocap import load_clip
>>> walk = load_clip("walk")
>>> walk.action, walk.joint_positions().shape[1:]
('walk', (15, 3))
"""

from __future__ import annotations

from plugins.mocap.amc import load_asf_amc
from plugins.mocap.bvh import load_bvh
from plugins.mocap.deepmimic import (
    humanoid_skeleton,
    humanoid_urdf_path,
    load_deepmimic,
    pybullet_joint_states,
    read_urdf_text,
)
from plugins.mocap.library import ACTIONS, clip_names, load_clip
from plugins.mocap.motion import Motion, Skeleton, forward_kinematics

__all__ = [
    "ACTIONS",
    "Motion",
    "Skeleton",
    "clip_names",
    "forward_kinematics",
    "humanoid_skeleton",
    "humanoid_urdf_path",
    "load_asf_amc",
    "load_bvh",
    "load_clip",
    "load_deepmimic",
    "pybullet_joint_states",
    "read_urdf_text",
]
