"""The ``bp`` metric on a tiny hand-written recording of ``motion.Beliefs`` channels."""

from __future__ import annotations

import pytest

from plugins.messages.inference import Beliefs
from plugins.metrics.iterations import BeliefPropagationIterations
from workbench.compare import compare


def test_iterations_and_convergence_equal_the_hand_count(recordings):
    # Multi-frame: 4, 6, 11 (did not converge), 3 iterations -> mean 6, max 11, 3 of 4 converged.
    multi = [(4, True), (6, True), (11, False), (3, True)]
    # Single-frame: the exact tree pass, one iteration every frame, always converged.
    run = recordings("bp", {
        "/pose/beliefs": [Beliefs(frame=f, iterations=i, converged=c) for f, (i, c) in enumerate(multi)],
        "/single/beliefs": [Beliefs(frame=f, iterations=1, converged=True) for f in range(4)],
    })

    result = compare([run], metrics=[BeliefPropagationIterations()]).runs[0]

    multi_summary = result.score("bp", "/pose/beliefs").summary
    assert multi_summary["iterations"] == pytest.approx(6.0)
    assert multi_summary["iterations.max"] == 11.0
    assert multi_summary["converged"] == pytest.approx(0.75)
    single = result.score("bp", "/single/beliefs").summary
    assert (single["iterations"], single["iterations.max"], single["converged"]) == (1.0, 1.0, 1.0)


def test_a_frame_without_beliefs_is_left_out_of_the_mean(recordings):
    # Frames 0 and 2 only: (2 + 8) / 2 = 5 iterations; frame 1 has no message at all.
    run = recordings("gap", {
        "/pose/beliefs": [Beliefs(frame=0, iterations=2, converged=True),
                          Beliefs(frame=2, iterations=8, converged=False)],
    })

    score = compare([run], metrics=[BeliefPropagationIterations()]).runs[0].score("bp", "/pose/beliefs")

    assert score.summary["iterations"] == pytest.approx(5.0)
    assert score.summary["iterations.max"] == 8.0
    assert score.summary["converged"] == pytest.approx(0.5)
