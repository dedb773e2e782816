"""The simulated part detector: each failure mode at its set rate, seeded and scale-free."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from plugins.hints.simulated import (
    DEFAULT_PARTS,
    PartNoise,
    SimulatedHints,
    mirror_index,
    simulate_part_hints,
    truth_parts,
)
from plugins.messages import Joint2D, Person2D, Pose2D
from workbench import Context

QUIET = PartNoise(
    position_sigma=0,
    drop_prob=0,
    occluded_drop_prob=0,
    duplicate_prob=0,
    false_parts_mean=0,
    swap_prob=0,
    reliability_jitter=0,
)
NAMES = list(DEFAULT_PARTS)
TRUTH = np.array([[100, 20], [100, 80], [70, 100], [130, 100], [85, 190], [115, 190]], float)
BOX = np.array([60.0, 0.0, 80.0, 200.0])


def standing_person(
    person_id: int = 0, scale: float = 1.0, hidden: tuple[str, ...] = ()
) -> Person2D:
    xy = {
        "head": (100, 20),
        "neck": (100, 40),
        "shoulder_l": (115, 45),
        "shoulder_r": (85, 45),
        "elbow_l": (125, 75),
        "elbow_r": (75, 75),
        "wrist_l": (130, 100),
        "wrist_r": (70, 100),
        "pelvis": (100, 115),
        "hip_l": (110, 115),
        "hip_r": (90, 115),
        "knee_l": (112, 155),
        "knee_r": (88, 155),
        "ankle_l": (115, 190),
        "ankle_r": (85, 190),
    }
    return Person2D(
        id=person_id,
        joints={
            name: Joint2D(x=x * scale, y=y * scale, visible=name not in hidden)
            for name, (x, y) in xy.items()
        },
    )


def simulate(noise: PartNoise, seed: int = 0, frames: int = 1, visible=None, size=50.0):
    rng = np.random.default_rng(seed)
    visible = np.ones(len(NAMES), bool) if visible is None else visible
    offset, results = None, []
    for _ in range(frames):
        result = simulate_part_hints(TRUTH, visible, NAMES, size, BOX, noise, rng, offset)
        offset = result.offset
        results.append(result)
    return results


def test_truth_parts_places_torso_between_shoulders_and_pelvis():
    names, points, visible = truth_parts(standing_person(hidden=("wrist_l",)), NAMES)
    assert names == NAMES
    np.testing.assert_allclose(points[1], [100, (45 + 115) / 2])
    np.testing.assert_allclose(points[[0, 2, 3, 4, 5]], TRUTH[[0, 3, 2, 5, 4]])
    assert visible.tolist() == [True, True, False, True, True, True]


def test_without_noise_the_detector_reports_the_truth_exactly():
    (result,) = simulate(QUIET)
    order = np.argsort(result.labels)
    assert result.labels[order].tolist() == list(range(6))
    np.testing.assert_allclose(result.points[order], TRUTH)
    np.testing.assert_allclose(result.reliability, 1.0)


def test_same_seed_same_output_other_seed_other_output():
    a, b, c = (
        simulate(PartNoise(), seed=4)[0],
        simulate(PartNoise(), seed=4)[0],
        simulate(PartNoise(), seed=5)[0],
    )
    np.testing.assert_array_equal(a.points, b.points)
    assert a.points.shape != c.points.shape or not np.allclose(a.points, c.points)


def test_position_error_has_the_set_spread_in_torso_lengths_and_correlation():
    noise = QUIET.model_copy(update={"position_sigma": 0.1, "position_correlation": 0.6})
    results = simulate(noise, frames=3000, size=40.0)
    offsets = np.array([r.offset for r in results])  # frames × parts × 2
    assert offsets.std() == pytest.approx(0.1, rel=0.05)
    lag1 = np.corrcoef(offsets[1:].ravel(), offsets[:-1].ravel())[0, 1]
    assert lag1 == pytest.approx(0.6, abs=0.05)
    errors = np.concatenate([r.error for r in results])
    assert np.sqrt((errors**2).mean() / 2) == pytest.approx(0.1 * 40.0, rel=0.05)


def test_drop_outs_are_likelier_when_occluded():
    noise = QUIET.model_copy(update={"drop_prob": 0.1, "occluded_drop_prob": 0.6})
    visible = np.array([True, True, True, False, False, False])
    results = simulate(noise, frames=2000, visible=visible)
    counts = np.bincount(np.concatenate([r.labels for r in results]), minlength=6) / 2000
    np.testing.assert_allclose(counts[:3], 0.9, atol=0.03)
    np.testing.assert_allclose(counts[3:], 0.4, atol=0.04)


def test_duplicates_and_false_parts_come_at_their_rates():
    noise = QUIET.model_copy(update={"duplicate_prob": 0.2, "false_parts_mean": 0.5})
    results = simulate(noise, frames=2000)
    origins = np.concatenate([r.origin for r in results])
    assert (origins == 1).sum() / 2000 == pytest.approx(6 * 0.2, rel=0.08)
    assert (origins == 2).sum() / 2000 == pytest.approx(0.5, rel=0.1)
    false = np.concatenate([r.points[r.origin == 2] for r in results])
    assert (false >= BOX[:2]).all() and (false <= BOX[:2] + BOX[2:]).all()


def test_swaps_exchange_left_and_right_labels():
    assert mirror_index(NAMES).tolist() == [0, 1, 3, 2, 5, 4]
    (result,) = simulate(QUIET.model_copy(update={"swap_prob": 1.0}))
    by_label = {
        int(label): point for label, point in zip(result.labels, result.points, strict=True)
    }
    np.testing.assert_allclose(by_label[NAMES.index("hand_l")], TRUTH[NAMES.index("hand_r")])
    np.testing.assert_allclose(by_label[NAMES.index("foot_r")], TRUTH[NAMES.index("foot_l")])
    assert result.reliability[result.labels == NAMES.index("hand_l")][0] < 0.01 + 1e-9


def test_reliability_falls_with_error():
    results = simulate(PartNoise(), frames=500)
    error = np.concatenate([r.error for r in results])
    reliability = np.concatenate([r.reliability for r in results])
    ranks = lambda v: np.argsort(np.argsort(v))  # noqa: E731
    assert np.corrcoef(ranks(error), ranks(reliability))[0, 1] < -0.6


def test_node_is_resolution_independent_and_seeded():
    params = SimulatedHints.Params(seed=3, noise={"false_parts_mean": 0.0, "duplicate_prob": 0.0})
    small = SimulatedHints(params, Context(node_id="sim"))
    large = SimulatedHints(params, Context(node_id="sim"))
    for t in range(5):
        a = small.process(t, pose=Pose2D(people=[standing_person(7)]))["hints"].people[0]
        b = large.process(t, pose=Pose2D(people=[standing_person(7, scale=3.0)]))["hints"].people[0]
        assert a.id == b.id == 7
        assert [p.name for p in a.parts] == [p.name for p in b.parts]
        np.testing.assert_allclose(
            [(p.x * 3, p.y * 3) for p in a.parts], [(p.x, p.y) for p in b.parts]
        )
        np.testing.assert_allclose(
            [p.reliability for p in a.parts], [p.reliability for p in b.parts]
        )
        assert set(p.name for p in a.parts) <= set(DEFAULT_PARTS)


def test_node_rejects_unknown_parts():
    with pytest.raises(ValidationError, match="unknown parts"):
        SimulatedHints.Params(parts=["head", "tail"])
    extended = SimulatedHints.Params(parts=["head", "elbow_l", "knee_r"], noise=QUIET)
    node = SimulatedHints(extended, Context(node_id="sim"))
    out = node.process(0, pose=Pose2D(people=[standing_person()]))["hints"].people[0]
    assert sorted((p.name, p.x, p.y) for p in out.parts) == [
        ("elbow_l", 125, 75),
        ("head", 100, 20),
        ("knee_r", 88, 155),
    ]
