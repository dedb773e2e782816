"""Belief-propagation effort, when a run records it: iterations per frame and how often BP converged.

Paper 000 says loopy BP "converges in several iterations"; this metric checks. It reads the
inference nodes' ``motion.Beliefs`` channels (``iterations`` and ``converged``, one message per
frame).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from workbench.compare import Metric, Score, Series, Stream

BELIEFS_TYPE = "motion.Beliefs"


class BeliefPropagationIterations(Metric):
    """Mean and maximum BP iterations per frame, and the share of frames where BP converged."""

    name: ClassVar[str] = "bp"
    title: ClassVar[str] = "Belief propagation"
    run_type: ClassVar[str] = BELIEFS_TYPE

    def evaluate(self, run: Mapping[str, Stream], truth: Stream | None, frames: np.ndarray) -> list[Score]:
        scores = []
        for topic, stream in run.items():
            iterations = np.array(
                [float(getattr(stream.at(f), "iterations", np.nan)) if stream.at(f) is not None else np.nan
                 for f in frames.tolist()]
            )
            converged = [getattr(m, "converged", None) for m in stream.messages.values()]
            flags = [bool(c) for c in converged if c is not None]
            known = iterations[~np.isnan(iterations)]
            summary = {
                "iterations": float(known.mean()) if known.size else float("nan"),
                "iterations.max": float(known.max()) if known.size else float("nan"),
                "converged": float(np.mean(flags)) if flags else float("nan"),
            }
            scores.append(
                Score(
                    metric=self.name,
                    topic=topic,
                    summary=summary,
                    per_frame={"iterations": Series(frames, iterations, "BP iterations")},
                    percent=frozenset({"converged"}),
                    lower_is_better=frozenset({"iterations", "iterations.max"}),
                )
            )
        return scores
