"""The built-in metrics of ``workbench compare`` and the ``workbench import`` command.

Registered through the same hooks a third-party metrics package implements.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from plugins.metrics.action import ActionAccuracy
from plugins.metrics.iterations import BeliefPropagationIterations
from plugins.metrics.keypoints import ImportCommand
from plugins.metrics.pose2d import CandidateRecall, Pose2DAccuracy
from plugins.metrics.pose3d import Pose3DError
from plugins.metrics.speed import Speed
from workbench import hookimpl

__all__ = [
    "ActionAccuracy",
    "BeliefPropagationIterations",
    "CandidateRecall",
    "ImportCommand",
    "Pose2DAccuracy",
    "Pose3DError",
    "Speed",
]


@hookimpl
def register_metrics(register: Callable[[Any], None]) -> None:
    for metric in (
        Pose2DAccuracy(), CandidateRecall(), Pose3DError(), ActionAccuracy(), Speed(),
        BeliefPropagationIterations(),
    ):
        register(metric)


@hookimpl
def register_commands(register: Callable[[Any], None]) -> None:
    register(ImportCommand())
