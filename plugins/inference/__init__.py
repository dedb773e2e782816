"""Paper 000's inference: the upper-body Markov network, belief propagation, per-view priors.

Modules: :mod:`bp` (belief propagation), :mod:`limb_evidence` (motion pixels per limb),
:mod:`priors` (learned ``P_ij`` tables), :mod:`model` (single- and multi-frame networks, view
selection), :mod:`training` (learning the priors), :mod:`nodes` and :mod:`commands` (the adapters).
"""

from __future__ import annotations

from workbench import hookimpl


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    from plugins.inference.nodes import MultiFrameInference, SingleFrameInference

    register(SingleFrameInference)
    register(MultiFrameInference)


@hookimpl
def register_commands(register):  # type: ignore[no-untyped-def]
    from plugins.inference.commands import TrainCommand

    register(TrainCommand())
