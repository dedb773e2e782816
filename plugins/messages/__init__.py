"""The vision message types every built-in plugin speaks: the public contract between them.

Plugins import these types (and nothing else of each other); a third-party plugin does the same.
"""

from __future__ import annotations

from plugins.messages.action import Action, PersonAction
from plugins.messages.camera import Camera
from plugins.messages.candidates import Candidates, JointCandidates
from plugins.messages.features import Face, Faces, SkinBlob, SkinBlobs
from plugins.messages.hints import BodyPart, BodyPartHints, PersonHints
from plugins.messages.image import Frame, Mask, ScoreMap
from plugins.messages.inference import BeliefHistory, Beliefs, JointBelief
from plugins.messages.pose import (
    ARM_JOINTS,
    JOINTS,
    Joint2D,
    Joint3D,
    Person2D,
    Person3D,
    Pose2D,
    Pose3D,
    ViewLabel,
)
from workbench import hookimpl

__all__ = [
    "ARM_JOINTS",
    "JOINTS",
    "Action",
    "BeliefHistory",
    "Beliefs",
    "BodyPart",
    "BodyPartHints",
    "Camera",
    "Candidates",
    "Face",
    "Faces",
    "Frame",
    "Joint2D",
    "Joint3D",
    "JointBelief",
    "JointCandidates",
    "Mask",
    "Person2D",
    "Person3D",
    "PersonAction",
    "PersonHints",
    "Pose2D",
    "Pose3D",
    "ScoreMap",
    "SkinBlob",
    "SkinBlobs",
    "ViewLabel",
]


@hookimpl
def register_message_types(register):  # type: ignore[no-untyped-def]
    for message_type in (
        Action, BeliefHistory, Beliefs, BodyPartHints, Camera, Candidates, Faces, Frame, Mask, Pose2D, Pose3D, ScoreMap,
        SkinBlobs, ViewLabel,
    ):
        register(message_type)
