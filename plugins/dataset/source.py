"""``source.rendered``: a rendered mocap clip as a video source with its truth, on the fly."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from plugins.dataset.render import render_clip
from plugins.dataset.truth import truth_messages
from plugins.messages import Action, Camera, Frame, Pose2D, Pose3D, ViewLabel
from plugins.mocap import Motion, load_clip
from workbench import InputError, Kind, Message, Node, Output


def load_motion(clip: str) -> Motion:
    """A library clip or a motion file; a clip that cannot be loaded is bad input (exit 2)."""
    try:
        return load_clip(clip)
    except (FileNotFoundError, ValueError) as error:
        raise InputError(f"cannot load clip '{clip}': {error}") from error

class RenderedParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    clip: str = Field("walk", description="clip name (see `workbench dataset clips`) or motion file path")
    view: str = Field("front", description="front, left, right, or the person's turn in degrees")
    frames: int | None = Field(None, ge=1, description="frames to render (default: the clip's length)")
    size: tuple[int, int] = Field((320, 240), description="image width, height in pixels")
    elevation: float = Field(8.0, description="camera elevation, degrees")
    distance: float = Field(3.5, gt=0, description="least camera distance, metres")
    fov: float = Field(45.0, gt=0, lt=180, description="vertical field of view, degrees")
    fps: float | None = Field(None, gt=0, description="resample the clip to this frame rate")
    camera: Literal["fixed", "follow"] = Field("fixed", description="still, or following the root")
    noise: float = Field(0.0, ge=0, description="Gaussian pixel noise, grey levels")
    texture: bool = Field(False, description="textured floor and backdrop")
    distractor: bool = Field(False, description="a skin-coloured ball moving beside the person")
    second_person: str | None = Field(None, description="clip of a second person (id 1)")
    seed: int = 0
    framing: Literal["full", "upper"] = Field(
        "full", description="keep the whole body in the picture, or only head, arms and torso"
    )


class RenderedSource(Node):
    name = "source.rendered"
    kind = Kind.SOURCE
    outputs = {
        "image": Output(Frame, "the rendered frame"),
        "pose2d": Output(Pose2D, "truth 2D joints, pixels, per person"),
        "pose3d": Output(Pose3D, "truth 3D joints in the camera frame, metres"),
        "camera": Output(Camera, "the camera"),
        "view": Output(ViewLabel, "the view of person 0"),
        "action": Output(Action, "each person's action label"),
    }
    Params = RenderedParams
    doc = "Render pybullet's humanoid driven by a motion-capture clip, with exact 2D/3D truth."

    def length(self) -> int | None:
        params: RenderedParams = self.params  # type: ignore[assignment]
        if params.frames is not None:
            return params.frames
        motion = load_motion(params.clip)
        return len(motion.resample(params.fps)) if params.fps else len(motion)

    def frames(self) -> Iterator[tuple[int, dict[str, Message]]]:
        params: RenderedParams = self.params  # type: ignore[assignment]
        second = load_motion(params.second_person) if params.second_person else None
        try:
            rendered = render_clip(
                load_motion(params.clip),
                view=params.view,
                size=params.size,
                frames=params.frames,
                elevation=params.elevation,
                distance=params.distance,
                fov=params.fov,
                fps=params.fps,
                follow=params.camera == "follow",
                noise=params.noise,
                texture=params.texture,
                distractor=params.distractor,
                second_person=second,
                seed=params.seed,
                framing=params.framing,
            )
            for frame in rendered:
                yield frame.time_ns, truth_messages(frame)
        except ValueError as error:
            raise InputError(f"cannot render clip '{params.clip}': {error}") from error
