"""The ragdolls as a Foxglove 3D scene: bones as lines, joints as spheres, the action as a label."""

from __future__ import annotations

import numpy as np

from plugins.ragdoll.body import JOINT_INDEX
from plugins.ragdoll.descriptor import SKELETON
from workbench.foxglove import (
    Color,
    LinePrimitive,
    LineType,
    Point3,
    Pose,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Time,
    Vector3,
)

_BONE_INDICES = [JOINT_INDEX[name] for bone in SKELETON for name in bone]
_PALETTE = ("#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7")


def ragdoll_entity(
    person_id: int, joints: np.ndarray, label: str | None, rays: np.ndarray, time_ns: int
) -> SceneEntity:
    """One person's ragdoll (15 joints, camera frame): bones as lines, the head as a sphere, and its
    active rays from the camera centre."""
    colour = Color.hex(_PALETTE[person_id % len(_PALETTE)])
    stamp = Time.from_ns(time_ns)
    points = Point3.from_rows(joints)
    lines = [LinePrimitive(type=LineType.LINE_LIST, thickness=0.02, points=points, indices=_BONE_INDICES,
                           color=colour)]
    if len(rays):
        depth = float(np.linalg.norm(joints[JOINT_INDEX["pelvis"]])) * 1.1
        ends = np.concatenate([np.zeros_like(rays), rays * depth], axis=1).reshape(-1, 3)
        lines.append(LinePrimitive(type=LineType.LINE_LIST, thickness=0.005, points=Point3.from_rows(ends),
                                   color=Color.rgba(0.0, 0.0, 0.0, 0.6)))
    head = joints[JOINT_INDEX["head"]]
    spheres = [SpherePrimitive(pose=Pose.at(*map(float, head)), size=Vector3.xyz(0.2, 0.2, 0.2), color=colour)]
    texts = []
    if label is not None:
        top = joints[JOINT_INDEX["head"]]
        texts.append(TextPrimitive(pose=Pose.at(float(top[0]), float(top[1]) - 0.25, float(top[2])),
                                   text=f"{person_id}: {label}", color=colour))
    return SceneEntity(
        timestamp=stamp, frame_id="camera", id=f"ragdoll/{person_id}", lines=lines, spheres=spheres,
        texts=texts,
    )


def ragdoll_scene(entities: list[SceneEntity], dropped: list[int], time_ns: int) -> SceneUpdate:
    """A scene update: remove the ragdolls of people no longer tracked, then draw the current ones."""
    stamp = Time.from_ns(time_ns)
    deletions = [
        SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletionType.MATCHING_ID, id=f"ragdoll/{i}")
        for i in dropped
    ]
    return SceneUpdate(deletions=deletions, entities=entities)
