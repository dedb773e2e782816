"""Paper 001's image module: labelled body-part hints per tracked person."""

from __future__ import annotations

from plugins.hints.silhouette import SilhouetteHints
from plugins.hints.simulated import SimulatedHints
from plugins.hints.track import TrackHints
from workbench import hookimpl


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    for node_type in (SimulatedHints, SilhouetteHints, TrackHints):
        register(node_type)
