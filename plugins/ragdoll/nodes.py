"""The ragdoll nodes: body-part hints in, per-person 3D ragdoll poses and action labels out."""

from __future__ import annotations

from dataclasses import replace
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.messages import (
    JOINTS,
    Action,
    BodyPartHints,
    Camera,
    Joint3D,
    Person3D,
    PersonAction,
    PersonHints,
    Pose3D,
)
from plugins.ragdoll.backend import Ragdoll, facing_camera
from plugins.ragdoll.bullet import PybulletRagdoll
from plugins.ragdoll.controller import ControlSettings, PersonRagdoll
from plugins.ragdoll.database import DatabaseConfig, MotionDatabase, library_clips
from plugins.ragdoll.planar import PymunkRagdoll
from plugins.ragdoll.rays import ANCHORS, assumed_camera, camera_up, initial_pelvis
from plugins.ragdoll.rigid_track import TrackSettings
from plugins.ragdoll.scene import ragdoll_entity, ragdoll_scene
from workbench import Context, Input, Kind, Node, Output
from workbench.foxglove import SceneUpdate


class RagdollParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    height: float = Field(1.75, gt=0, description="stature of every ragdoll, metres")
    fps: float = Field(30.0, gt=0, description="video frame rate; the database is resampled to it")
    steps: int = Field(6, ge=1, description="simulation sub-steps per frame (together they span the frame)")
    settle: int = Field(
        5, ge=0,
        description="passes of a person's first frame, time frozen, in which the ragdoll takes the rays' pose",
    )
    max_trunk_tilt: float = Field(
        60.0, gt=0, le=180, description="trunk tilt (degrees) beyond which a frame's rays do not move the position track"
    )
    ray_gain: float = Field(900.0, ge=0, description="ray force per metre and kilogram (1/s²)")
    prediction_gain: float = Field(300.0, ge=0, description="point force toward the prediction (1/s²)")
    upright_gain: float = Field(
        50.0, ge=0, description="pull of the trunk over the hips, as a torque (1/s²): keeps a gravity-free ragdoll up"
    )
    ray_sigma: float = Field(0.35, gt=0, description="ray-to-body distance scale, in statures")
    min_score: float = Field(0.01, ge=0, description="reliability × closeness below which a ray is ignored")
    swap_sides: bool = Field(
        False,
        description="a left-labelled hint may serve the right body (lets the ragdoll settle mirrored, facing away)",
    )
    track_accel: float = Field(
        1.0, ge=0, description="std of a person's white acceleration (m/s² per √Hz) in the position track"
    )
    track_speed: float = Field(9.0, ge=0, description="std of a person's velocity at first sight, m/s (up to a sprint)")
    depth_share: float = Field(
        0.15, gt=0, description="std of the first position (from the box height) as a share of its distance"
    )
    # 2 px: the simulated detector's 0.1 torso lengths on a 45–130 px person are 1.4–4 px.
    hint_noise_px: float = Field(2.0, gt=0, description="std of a hint's position, pixels")
    travel_speed: float = Field(
        0.5, ge=0, description="hip speed (m/s) above which the ragdoll turns to face where it goes"
    )
    max_turn_deg: float = Field(5.0, ge=0, description="most that turn per frame, degrees (0: never turn)")
    # 0.07: a rendered frontal run (angular stature 0.14–0.44) keeps 80–98% of its depth travel,
    # the real clip's far pedestrians (~0.08) about half (notes/paper001.md, 2026-12-14).
    sight_scale: float = Field(
        0.07, ge=0,
        description="angular stature (rad) at which travel along the line of sight counts half in the speed",
    )
    max_unseen: int = Field(5, ge=0, description="frames a person may be missing before the ragdoll goes")
    clips: list[str] | None = Field(None, description="database clips (default: the whole library)")
    actions: list[str] | None = Field(None, description="keep only clips with these actions, e.g. [stand, walk, run]")
    history: int = Field(1, ge=1, description="frames per query: 1 is the paper, more uses the past")
    temporal: Literal["stack", "velocity"] = "stack"
    temporal_weight: float = Field(1.0, ge=0)
    mirror: bool = Field(True, description="add each capture's mirror image to the database")
    speed_weight: float = Field(
        2.0, ge=0, description="weight of the hips' travel speed (statures/s) in the query; 0: pose only"
    )
    speed_window: float = Field(0.4, gt=0, description="seconds the captures' travel speed spans (the database)")
    neighbours: int = Field(1, ge=1, description="nearest neighbours voting for the label")
    cache_dir: str | None = Field(None, description="database cache (default ~/.cache/motion-workbench/ragdoll)")
    image_width: int = Field(640, gt=0, description="image size for the assumed camera (no camera input)")
    image_height: int = Field(480, gt=0)
    focal: float = Field(1.0, gt=0, description="assumed focal length in image widths")
    default_depth: float = Field(5.0, gt=0, description="start depth when the hints do not tell, metres")


_INPUTS = {
    "hints": Input(BodyPartHints, doc="labelled 2D body-part points per tracked person"),
    "camera": Input(Camera, required=False, doc="the camera; unconnected, an upright one is assumed"),
}
_OUTPUTS = {
    "pose3d": Output(Pose3D, doc="ragdoll joints per person, camera frame"),
    "action": Output(Action, doc="nearest-neighbour action label per person"),
    "scene": Output(SceneUpdate, doc="the ragdolls and their active rays as a 3D scene"),
}


class _RagdollNode(Node):
    kind = Kind.STREAM
    inputs = _INPUTS
    outputs = _OUTPUTS

    def __init__(self, params: BaseModel, context: Context) -> None:
        super().__init__(params, context)
        p: Any = params
        self.settings = ControlSettings(
            steps=p.steps, settle=p.settle, ray_gain=p.ray_gain, prediction_gain=p.prediction_gain,
            upright_gain=p.upright_gain, max_trunk_tilt_deg=p.max_trunk_tilt,
            ray_sigma=p.ray_sigma, min_score=p.min_score, swap_sides=p.swap_sides,
            neighbours=p.neighbours, fps=p.fps,
            travel_speed=p.travel_speed, max_turn_deg=p.max_turn_deg, sight_scale=p.sight_scale,
            track=TrackSettings(accel=p.track_accel, speed=p.track_speed, depth_share=p.depth_share),
        )
        config = DatabaseConfig(
            fps=p.fps, history=p.history, temporal=p.temporal, temporal_weight=p.temporal_weight,
            mirror=p.mirror, speed_weight=p.speed_weight, speed_window=p.speed_window,
        )
        self.database = MotionDatabase.cached(library_clips(p.clips, p.actions), config, p.cache_dir)
        self.people: dict[int, PersonRagdoll] = {}
        # A frame's sub-steps span the frame's duration, so the ragdoll moves in the person's time.
        self.timestep = 1.0 / (p.fps * p.steps)

    def make_ragdoll(self, pelvis: np.ndarray, up: np.ndarray) -> Ragdoll:
        raise NotImplementedError

    def process(self, frame: int, **inputs: Any) -> dict[str, Any]:
        p: Any = self.params
        hints: BodyPartHints = inputs["hints"]
        camera: Camera = inputs.get("camera") or assumed_camera(p.image_width, p.image_height, p.focal)
        up = camera_up(camera)
        seen = {person.id for person in hints.people}
        dropped = self._age(seen)
        poses, actions, entities = [], [], []
        time_ns = int(round(frame / p.fps * 1e9))
        for person in hints.people:
            tracked = self._track(person, camera, up)
            parts = [part for part in person.parts if part.name in ANCHORS]
            pixels = np.array([[part.x, part.y] for part in parts]).reshape(-1, 2)
            directions = camera.ray(pixels) if len(parts) else np.zeros((0, 3))
            reliability = np.array([part.reliability for part in parts])
            match = tracked.step(directions, [part.name for part in parts], reliability)
            _, joints = tracked.ragdoll.state()
            poses.append(Person3D(id=person.id, joints={
                name: Joint3D(x=float(x), y=float(y), z=float(z)) for name, (x, y, z) in zip(JOINTS, joints, strict=True)
            }))
            label = match.label if match else None
            if match is not None:
                actions.append(PersonAction(id=person.id, label=match.label, score=match.score))
            entities.append(ragdoll_entity(person.id, joints, label, tracked.active_rays, time_ns))
        return {
            "pose3d": Pose3D(frame=frame, frame_id="camera", people=poses),
            "action": Action(frame=frame, people=actions),
            "scene": ragdoll_scene(entities, dropped, time_ns),
        }

    def _track(self, person: PersonHints, camera: Camera, up: np.ndarray) -> PersonRagdoll:
        tracked = self.people.get(person.id)
        if tracked is None:
            p: Any = self.params
            pixels = np.array([[part.x, part.y] for part in person.parts]).reshape(-1, 2)
            pelvis = initial_pelvis(camera, pixels, person.box, p.height, p.default_depth)
            # A hint's pixel noise as an angle, for this camera.
            track = replace(self.settings.track, angle=p.hint_noise_px / camera.fy)
            settings = replace(self.settings, track=track)
            tracked = PersonRagdoll(self.make_ragdoll(pelvis, up), up, settings, self.database)
            self.people[person.id] = tracked
        tracked.unseen = 0
        return tracked

    def _age(self, seen: set[int]) -> list[int]:
        """Count frames unseen; drop (and return) the people missing for too long."""
        dropped = []
        for person_id, tracked in list(self.people.items()):
            if person_id in seen:
                continue
            tracked.unseen += 1
            if tracked.unseen > self.params.max_unseen:  # type: ignore[attr-defined]
                tracked.ragdoll.close()
                del self.people[person_id]
                dropped.append(person_id)
        return dropped

    def close(self) -> None:
        for tracked in self.people.values():
            tracked.ragdoll.close()
        self.people.clear()


class PybulletRagdollNode(_RagdollNode):
    """Paper 001's ragdoll in pybullet: 17 bodies, 1–3 DOF limited joints, pulled by hint rays."""

    name: ClassVar[str] = "ragdoll.pybullet"
    doc: ClassVar[str] = (
        "Per tracked person a 17-body pybullet ragdoll pulled toward the rays of its body-part hints and "
        "toward its motion-capture prediction; its nearest capture pose labels the frame's action."
    )

    class Params(RagdollParams):
        gravity: float = Field(0.0, ge=0, description="m/s² along world down; 0 floats the ragdoll")
        damping: float = Field(10.0, ge=0, description="link velocity damping (1/s)")

    def make_ragdoll(self, pelvis: np.ndarray, up: np.ndarray) -> Ragdoll:
        p: Any = self.params
        return PybulletRagdoll(
            p.height, facing_camera(pelvis, up), gravity=p.gravity, linear_damping=p.damping,
            angular_damping=p.damping, timestep=self.timestep,
        )


class PymunkRagdollNode(_RagdollNode):
    """The planar pymunk ragdoll in the image plane: the cheap backend to A/B against pybullet."""

    name: ClassVar[str] = "ragdoll.pymunk"
    doc: ClassVar[str] = (
        "Per tracked person a planar 17-body pymunk ragdoll in the image plane at the person's depth, "
        "pulled by 2D forces toward its hints and its motion-capture prediction."
    )

    class Params(RagdollParams):
        plane: Literal["sagittal", "frontal"] = Field(
            "sagittal", description="sagittal: people seen from the side; frontal: facing the camera"
        )
        facing: Literal["right", "left"] = Field("right", description="image direction a sagittal ragdoll faces")
        damping: float = Field(40.0, ge=0, description="velocity damping (1/s)")

    def make_ragdoll(self, pelvis: np.ndarray, up: np.ndarray) -> Ragdoll:
        p: Any = self.params
        return PymunkRagdoll(
            p.height, pelvis, plane=p.plane, facing=1 if p.facing == "right" else -1, damping=p.damping,
            timestep=self.timestep,
        )
