"""The rendered benchmark: pybullet's humanoid driven by mocap clips, with exact 2D/3D truth.

Registers the ``source.rendered`` node and the ``workbench dataset`` command; the pure API is
:func:`render_clip` (one :class:`RenderedFrame` per frame).
"""

from __future__ import annotations

from plugins.dataset.commands import DatasetCommand, contact_sheet, render_to_directory
from plugins.dataset.placement import VIEW_AZIMUTHS, view_azimuth, view_label
from plugins.dataset.render import RenderedFrame, render_clip
from plugins.dataset.source import RenderedSource
from plugins.dataset.truth import TRUTH_TOPICS, truth_messages
from plugins.dataset.truth_source import TruthSource
from workbench import hookimpl

__all__ = [
    "TRUTH_TOPICS",
    "VIEW_AZIMUTHS",
    "DatasetCommand",
    "RenderedFrame",
    "RenderedSource",
    "TruthSource",
    "contact_sheet",
    "render_clip",
    "render_to_directory",
    "truth_messages",
    "view_azimuth",
    "view_label",
]


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    register(RenderedSource)
    register(TruthSource)


@hookimpl
def register_commands(register):  # type: ignore[no-untyped-def]
    register(DatasetCommand())
