"""``dataset.truth``: a rendered dataset folder's truth as a source, so nodes can use it as input.

``workbench run SPEC --input DIR`` binds ``DIR/truth.mcap`` to ``${input.truth}``; a simulated
detector or a node that needs the camera takes it from here.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field

from plugins.dataset.truth import TRUTH_TOPICS
from plugins.messages import Action, Camera, Pose2D, Pose3D, ViewLabel
from workbench import InputError, Kind, Message, Node, Output
from workbench.recording import Recording


class TruthParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    path: str = Field(description="the truth recording, e.g. ${input.truth} for DIR/truth.mcap")


class TruthSource(Node):
    """The /truth/* topics of a rendered dataset, one message per port per frame."""

    name: ClassVar[str] = "dataset.truth"
    kind: ClassVar[Kind] = Kind.SOURCE
    outputs = {
        "pose2d": Output(Pose2D, "truth 2D joints, pixels"),
        "pose3d": Output(Pose3D, "truth 3D joints, camera frame"),
        "camera": Output(Camera),
        "view": Output(ViewLabel),
        "action": Output(Action),
    }
    Params = TruthParams

    def __init__(self, params: TruthParams, context) -> None:  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        types = {t.type_name: t for t in (Pose2D, Pose3D, Camera, ViewLabel, Action)}
        self.recording = Recording(Path(params.path), types=types)
        missing = [t for t in TRUTH_TOPICS.values() if t not in self.recording.topics()]
        if missing:
            raise InputError(f"truth recording '{params.path}' lacks {', '.join(missing)}")

    def length(self) -> int | None:
        return min(self.recording.counts()[t] for t in TRUTH_TOPICS.values())

    def frames(self) -> Iterator[tuple[int, dict[str, Message]]]:
        port_of = {topic: port for port, topic in TRUTH_TOPICS.items()}
        current: dict[str, Message] = {}
        stamp = 0
        for topic, time_ns, message in self.recording.messages(list(port_of)):
            if current and message.frame != next(iter(current.values())).frame:
                yield stamp, current
                current = {}
            current[port_of[topic]] = message
            stamp = time_ns
        if current:
            yield stamp, current
