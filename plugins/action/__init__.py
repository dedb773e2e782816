"""Temporal filters of per-frame action labels: paper 001's named next step."""

from __future__ import annotations

from plugins.action.hmm import ActionHMM, ActionHMMWindow
from plugins.action.vote import ActionVote
from workbench import hookimpl


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    for node_type in (ActionVote, ActionHMM, ActionHMMWindow):
        register(node_type)
