"""Motion Workbench: a typed dataflow engine for pipelines of plugins, with MCAP recordings.

This package is the engine; it knows nothing of vision. Its public API is what plugins import.
"""

from __future__ import annotations

import pluggy

from workbench.commands import Command
from workbench.errors import InputError, NodeFailure, SpecError, WorkbenchError
from workbench.messages import ArrayOf, Message, Timing
from workbench.node import Context, Input, Kind, Node, NoParams, Output, Window

__version__ = "0.1.0"

hookimpl = pluggy.HookimplMarker("workbench")
"""Marks a plugin's implementation of a hook in :mod:`workbench.hookspecs`."""

__all__ = [
    "ArrayOf",
    "Command",
    "Context",
    "Input",
    "InputError",
    "Kind",
    "Message",
    "Node",
    "NoParams",
    "NodeFailure",
    "Output",
    "SpecError",
    "Timing",
    "Window",
    "WorkbenchError",
    "__version__",
    "hookimpl",
]
