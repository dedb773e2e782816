"""Image features of paper 000 (Gao & Shi, §1.2, §4.1.1): motion energy, the tracked face, skin
colour; the foreground against a still camera's background; and overlays of what they found."""

from __future__ import annotations

from plugins.features.commands import FeaturesCommand
from plugins.features.face import FaceTrack
from plugins.features.foreground import Foreground
from plugins.features.motion import MotionEnergy
from plugins.features.overlay import FeatureOverlay
from plugins.features.skin import Skin
from workbench import hookimpl


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    for node_type in (MotionEnergy, Foreground, FaceTrack, Skin, FeatureOverlay):
        register(node_type)


@hookimpl
def register_commands(register):  # type: ignore[no-untyped-def]
    register(FeaturesCommand())
