"""The plugin registry: one pluggy ``PluginManager`` fed by the ``workbench.plugins`` entry points.

The built-in plugins under ``plugins/`` are registered through the same entry points as a
third-party package's. ``WORKBENCH_PLUGINS=name,name`` loads only the named entry points (tests use
it to stay hermetic). A plugin that fails to import is recorded with its error; the others load.
"""

from __future__ import annotations

import difflib
import functools
import importlib.metadata
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import pluggy

from workbench import foxglove, hookspecs
from workbench.commands import Command
from workbench.messages import Message, Timing
from workbench.node import Kind, Node

ENTRY_POINT_GROUP = "workbench.plugins"
ONLY_VARIABLE = "WORKBENCH_PLUGINS"


@dataclass(frozen=True)
class PluginInfo:
    """One entry point: what it registered, or why it failed to load."""

    name: str
    module: str
    distribution: str
    version: str
    node_types: tuple[str, ...] = ()
    message_types: tuple[str, ...] = ()
    commands: tuple[str, ...] = ()
    metrics: tuple[str, ...] = ()
    error: str | None = None


@dataclass
class Registry:
    """Everything the loaded plugins registered, by stable name."""

    node_types: dict[str, type[Node]] = field(default_factory=dict)
    message_types: dict[str, type[Message]] = field(default_factory=dict)
    commands: dict[str, Command] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    plugins: list[PluginInfo] = field(default_factory=list)
    node_plugin: dict[str, PluginInfo] = field(default_factory=dict)

    def node_type(self, name: str) -> type[Node]:
        """The node type registered as ``name``; KeyError with close matches otherwise."""
        try:
            return self.node_types[name]
        except KeyError:
            raise KeyError(unknown_name_message("plugin", name, self.node_types)) from None

    def version_of(self, node_type: str) -> str:
        info = self.node_plugin.get(node_type)
        return info.version if info else "0"


def unknown_name_message(what: str, name: str, known: Mapping[str, Any] | list[str]) -> str:
    """``unknown plugin 'x' (did you mean 'y'?)`` — the sentence every lookup failure uses."""
    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.8)
    hint = f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""
    return f"unknown {what} '{name}'{hint}"


def _engine_message_types() -> list[type[Message]]:
    named = (getattr(foxglove, n) for n in dir(foxglove))
    fox = [t for t in named if isinstance(t, type) and issubclass(t, Message) and t is not Message]
    return [Timing, *fox]


def _collector(kind: str, into: dict[str, Any], names: list[str]) -> Any:
    def register(item: Any) -> None:
        if kind == "node":
            if not (isinstance(item, type) and issubclass(item, Node)) or not hasattr(item, "name"):
                raise TypeError(f"register_node_types: {item!r} is not a Node subclass with a name")
            if item.kind is Kind.SOURCE and item.inputs:
                raise TypeError(f"node type '{item.name}' is a source but declares inputs")
            key = item.name
        elif kind == "message":
            if not (isinstance(item, type) and issubclass(item, Message)):
                raise TypeError(f"register_message_types: {item!r} is not a Message subclass")
            key = item.type_name
        else:
            key = item.name
        into[key] = item
        names.append(key)

    return register


def _load_one(pm: pluggy.PluginManager, ep: importlib.metadata.EntryPoint, registry: Registry) -> None:
    dist = ep.dist
    dist_name = dist.metadata["Name"] if dist is not None else "?"
    version = dist.version if dist is not None else "0"
    module: Any = None
    try:
        module = ep.load()
        pm.register(module, name=ep.name)
        found: dict[str, list[str]] = {"node": [], "message": [], "command": [], "metric": []}
        staged: dict[str, dict[str, Any]] = {k: {} for k in found}
        caller = pm.subset_hook_caller
        others = [p for p in pm.get_plugins() if p is not module]
        caller("register_node_types", others)(register=_collector("node", staged["node"], found["node"]))
        caller("register_message_types", others)(
            register=_collector("message", staged["message"], found["message"])
        )
        caller("register_commands", others)(
            register=_collector("command", staged["command"], found["command"])
        )
        caller("register_metrics", others)(register=_collector("metric", staged["metric"], found["metric"]))
    except Exception as exc:  # a broken plugin must not take the others down with it
        if module is not None and pm.is_registered(module):
            pm.unregister(module)
        registry.plugins.append(
            PluginInfo(ep.name, ep.value, dist_name, version, error=f"{type(exc).__name__}: {exc}")
        )
        return
    info = PluginInfo(
        ep.name, ep.value, dist_name, version,
        node_types=tuple(found["node"]), message_types=tuple(found["message"]),
        commands=tuple(found["command"]), metrics=tuple(found["metric"]),
    )
    registry.plugins.append(info)
    registry.node_types.update(staged["node"])
    registry.message_types.update(staged["message"])
    registry.commands.update(staged["command"])
    registry.metrics.update(staged["metric"])
    for name in found["node"]:
        registry.node_plugin[name] = info


def load_registry(only: str | None = None) -> Registry:
    """Load every ``workbench.plugins`` entry point (or only those named in ``only``/the variable)."""
    wanted = only if only is not None else os.environ.get(ONLY_VARIABLE)
    names = {n.strip() for n in wanted.split(",") if n.strip()} if wanted else None
    pm = pluggy.PluginManager("workbench")
    pm.add_hookspecs(hookspecs)
    registry = Registry()
    for message_type in _engine_message_types():
        registry.message_types[message_type.type_name] = message_type
    entry_points = sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)
    seen: set[str] = set()
    for ep in entry_points:
        if ep.name in seen or (names is not None and ep.name not in names):
            continue
        seen.add(ep.name)
        _load_one(pm, ep, registry)
    return registry


@functools.lru_cache(maxsize=4)
def default_registry(only: str | None = None) -> Registry:
    """The registry for this process, loaded once per ``only`` value."""
    return load_registry(only if only is not None else os.environ.get(ONLY_VARIABLE))
