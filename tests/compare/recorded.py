"""Tiny hand-made recordings for the compare tests: writers of messages by topic."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

from plugins.messages import Joint2D, Person2D, Pose2D
from workbench import Message, Timing
from workbench.recording import Recorder

FRAME_NS = 33_333_333


def write_recording(
    path: Path,
    channels: Mapping[str, Iterable[Message]],
    metadata: Mapping[str, str] | None = None,
) -> Path:
    """A recording with the given messages per topic; log time follows each message's frame."""
    with Recorder(path, metadata={"workbench": dict(metadata or {})}) as recorder:
        for topic, messages in channels.items():
            for message in messages:
                recorder.write(topic, message, message.frame * FRAME_NS)
    return path


def pose(frame: int, joints: Mapping[str, tuple[float, float]], person: int = 0) -> Pose2D:
    """One person's 2D pose."""
    return Pose2D(
        frame=frame,
        people=[Person2D(id=person, joints={n: Joint2D(x=x, y=y) for n, (x, y) in joints.items()})],
    )


def timings(node: str, seconds: float, frames: Iterable[int]) -> list[Timing]:
    return [Timing(frame=f, node=node, seconds=seconds) for f in frames]
