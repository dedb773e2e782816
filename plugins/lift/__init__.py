"""Lifting 2D poses to 3D: Taylor's (2000) orthographic reconstruction (paper 000's last stage)."""

from __future__ import annotations

from workbench import hookimpl


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    from plugins.lift.nodes import TaylorLifter

    register(TaylorLifter)
