"""Paper 001, "ragdolls in action": hint rays pull a physics ragdoll per person; its pose, described
by relative angles, finds its nearest neighbour in a motion-capture database, which predicts the
next pose and labels the frame's action.

The algorithm cores are plain functions and classes usable without the engine: :mod:`.rays`
(rays, their choice, ``ray_force``), :mod:`.descriptor` (``pose_descriptor``), :mod:`.database`
(``MotionDatabase``), :mod:`.bullet` and :mod:`.planar` (the two physics backends).
"""

from __future__ import annotations

from plugins.ragdoll.body import BODIES
from plugins.ragdoll.bullet import PybulletRagdoll
from plugins.ragdoll.database import Clip, DatabaseConfig, MotionDatabase, library_clips
from plugins.ragdoll.descriptor import pose_descriptor, temporal_descriptor
from plugins.ragdoll.nodes import PybulletRagdollNode, PymunkRagdollNode
from plugins.ragdoll.planar import PymunkRagdoll
from plugins.ragdoll.rays import choose_rays, nearest_point_on_ray, ray_force
from workbench import hookimpl

__all__ = [
    "BODIES",
    "Clip",
    "DatabaseConfig",
    "MotionDatabase",
    "PybulletRagdoll",
    "PybulletRagdollNode",
    "PymunkRagdoll",
    "PymunkRagdollNode",
    "choose_rays",
    "library_clips",
    "nearest_point_on_ray",
    "pose_descriptor",
    "ray_force",
    "temporal_descriptor",
]


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    register(PybulletRagdollNode)
    register(PymunkRagdollNode)
