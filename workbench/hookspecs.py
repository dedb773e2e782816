"""The hooks a plugin implements. Each receives a ``register`` callback and calls it per item."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pluggy

hookspec = pluggy.HookspecMarker("workbench")


@hookspec
def register_node_types(register: Callable[[type[Any]], None]) -> None:
    """Register node types: ``register(NodeClass)`` for each ``workbench.Node`` subclass."""


@hookspec
def register_message_types(register: Callable[[type[Any]], None]) -> None:
    """Register message types: ``register(MessageClass)`` for each ``workbench.Message`` subclass."""


@hookspec
def register_metrics(register: Callable[[Any], None]) -> None:
    """Register metrics for ``workbench compare``: ``register(metric)`` for each ``workbench.Metric``."""


@hookspec
def register_commands(register: Callable[[Any], None]) -> None:
    """Register CLI commands: ``register(command)`` for each ``workbench.Command``."""
