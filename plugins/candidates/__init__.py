"""Candidate states of the arm joints (paper 000, §4.1.2): detected from features, or a uniform grid;
and the post-inference shoulder refinement."""

from __future__ import annotations

from plugins.candidates.detected import DetectedCandidates
from plugins.candidates.refine import RefineShoulders
from plugins.candidates.uniform import UniformCandidates
from workbench import hookimpl


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    for node_type in (DetectedCandidates, UniformCandidates, RefineShoulders):
        register(node_type)
