"""The ``lift.taylor`` node: 2D poses to 3D by Taylor's orthographic reconstruction."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.lift.taylor import bone_lengths, reconstruct
from plugins.messages import Joint3D, Person3D, Pose2D, Pose3D
from workbench import Context, Input, Kind, Node, Output
from workbench.foxglove import (
    Color,
    LinePrimitive,
    LineType,
    Point3,
    Pose,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Time,
    Vector3,
)


class TaylorParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    height: float = Field(1.75, gt=0, description="the person's height (m): sets bone lengths")
    reference_depth: float = Field(3.0, gt=0, description="Z0, the root joint's depth (m)")
    scale: float | None = Field(
        None, gt=0, description="pixels per metre; default: the smallest every bone allows"
    )
    min_confidence: float = Field(0.0, ge=0, description="joints below it are not lifted")


def scene_of(pose: Pose3D, lengths: dict[tuple[str, str], float]) -> SceneUpdate:
    """A Foxglove scene of the skeletons: a sphere per joint, a line per bone. Entities carry a
    zero timestamp: the recording's log time places them."""
    entities = []
    for person in pose.people:
        joints = person.joints
        spheres = [
            SpherePrimitive(
                pose=Pose(position=Vector3(x=j.x, y=j.y, z=j.z)),
                size=Vector3(x=0.05, y=0.05, z=0.05),
                color=Color(r=0.2, g=0.8, b=0.2) if name.endswith("_l") else Color(r=0.9, g=0.3, b=0.2),
            )
            for name, j in joints.items()
        ]
        segments = [
            Point3(x=joints[end].x, y=joints[end].y, z=joints[end].z)
            for bone in lengths
            if bone[0] in joints and bone[1] in joints
            for end in bone
        ]
        lines = [LinePrimitive(type=LineType.LINE_LIST, thickness=0.02, points=segments,
                               color=Color(r=1.0, g=1.0, b=1.0))] if segments else []
        entities.append(SceneEntity(timestamp=Time(sec=0, nsec=0), frame_id=pose.frame_id,
                                    id=f"person_{person.id}", spheres=spheres, lines=lines))
    return SceneUpdate(entities=entities)


class TaylorLifter(Node):
    name = "lift.taylor"
    kind = Kind.STREAM
    inputs = {"pose2d": Input(Pose2D)}
    outputs = {
        "pose3d": Output(Pose3D, doc="joints in metres, camera axes, root at depth Z0"),
        "scene": Output(SceneUpdate, doc="the 3D skeletons for Foxglove"),
    }
    Params = TaylorParams
    doc = (
        "Taylor (2000) orthographic 3D recovery: bone lengths from body proportions, the scale "
        "bounded by every bone, per-bone depth sign from joint limits and the previous frame."
    )

    def __init__(self, params: TaylorParams, context: Context) -> None:
        super().__init__(params, context)
        self.lengths = bone_lengths(params.height)
        # Frame order is guaranteed (a stream node): each person's last pose steers the signs.
        self._previous: dict[int, dict[str, np.ndarray]] = {}

    def process(self, frame: int, pose2d: Pose2D) -> dict:
        people = []
        for person in pose2d.people:
            points = {
                name: np.array([j.x, j.y])
                for name, j in person.joints.items()
                if j.confidence >= self.params.min_confidence
            }
            linked = {j for bone in self.lengths for j in bone if bone[0] in points and bone[1] in points}
            if not linked:
                continue
            result = reconstruct(
                {name: p for name, p in points.items() if name in linked},
                self.lengths,
                scale=self.params.scale,
                reference_depth=self.params.reference_depth,
                previous=self._previous.get(person.id),
            )
            self._previous[person.id] = result.points
            people.append(Person3D(id=person.id, joints={
                name: Joint3D(x=float(p[0]), y=float(p[1]), z=float(p[2]),
                              confidence=person.joints[name].confidence)
                for name, p in result.points.items()
            }))
        pose3d = Pose3D(frame_id="camera", people=people)
        return {"pose3d": pose3d, "scene": scene_of(pose3d, self.lengths)}
