"""Prior tables: the grid, the paper's learning rule (Eqs. 9-11), the truth histogram, the files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from plugins.inference.model import EvidenceParams, frame_evidence
from plugins.inference.priors import (
    ARM_PAIRS,
    ArmPriors,
    PersonFrame,
    PriorGrid,
    check_training_clips,
    default_prior_paths,
    histogram_priors,
    punish_invalid_pairs,
    valid_configuration,
)
from plugins.inference.training import TrainingFrame, train_by_feedback, train_from_truth
from tests.inference.synthetic import PERSON, observation, random_pose

SMALL = PriorGrid(x_min=0.0, x_max=1.0, y_min=0.0, y_max=0.0, step=1.0)  # two points: (0,0), (1,0)


def test_grid_takes_the_nearest_point_and_clamps_off_grid_positions():
    grid = PriorGrid(x_min=-1, x_max=1, y_min=0, y_max=1, step=0.5)
    assert grid.shape == (3, 5) and grid.n_points == 15
    index = grid.index(np.array([[-1.0, 0.0], [0.26, 0.74], [5.0, -3.0], [-9.0, 9.0]]))
    np.testing.assert_array_equal(index, [0, 1 * 5 + 3, 4, 2 * 5 + 0])
    np.testing.assert_allclose(grid.points()[index[1]], [0.5, 0.5])


def test_person_frame_is_the_shoulder_midpoint_in_shoulder_widths():
    person = PersonFrame.from_shoulders(np.array([180.0, 80.0]), np.array([140.0, 80.0]))
    np.testing.assert_allclose(person.normalise(np.array([[200.0, 120.0]])), [[1.0, 1.0]])


def test_uniform_start_is_eq_9():
    priors = ArmPriors.uniform("front", SMALL)
    for table in priors.tables.values():
        np.testing.assert_allclose(table, np.full((2, 2), 0.25))


def test_punishment_is_eqs_10_and_11():
    table = np.full((2, 2), 0.25)
    estimated_i = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    estimated_j = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    # Pair (0,1) wrong twice, pair (1,1) right once: cell (0,1) is divided by T² = 4.
    learned = punish_invalid_pairs(table, estimated_i, estimated_j, np.array([False, False, True]),
                                   SMALL, factor=2.0)
    expected = np.array([[0.25, 0.25 / 4], [0.25, 0.25]])
    np.testing.assert_allclose(learned, expected / expected.sum())
    with pytest.raises(ValueError):
        punish_invalid_pairs(table, estimated_i, estimated_j, np.ones(3, bool), SMALL, factor=1.0)


def test_valid_configuration_needs_every_joint_near_the_truth():
    est = [np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([[1.0, 0.0], [5.0, 0.0]])]
    truth = [np.zeros((2, 2)), np.array([[0.0, 0.0], [0.0, 0.0]])]
    np.testing.assert_array_equal(valid_configuration(est, truth, np.array([2.0, 2.0])), [True, False])


def test_truth_histogram_counts_pairs():
    positions = {name: np.zeros((3, 2)) for pair in ARM_PAIRS for name in pair}
    positions["elbow_l"] = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    tables = histogram_priors(positions, SMALL, smoothing=0.0, floor=0.0)
    np.testing.assert_allclose(tables[("shoulder_l", "elbow_l")], [[1 / 3, 2 / 3], [0, 0]])
    floored = histogram_priors(positions, SMALL, smoothing=0.0, floor=0.2)
    assert floored[("shoulder_l", "elbow_l")][1, 1] == pytest.approx(0.05)
    for table in floored.values():
        assert table.sum() == pytest.approx(1.0)


def test_tables_round_trip_through_files_with_a_header(tmp_path):
    rng = np.random.default_rng(0)
    priors = train_from_truth(
        [TrainingFrame("walk", pose, PERSON) for pose in (random_pose(rng) for _ in range(50))],
        "left",
    )
    path = tmp_path / "left.npz"
    priors.save(path)
    loaded = ArmPriors.load(path)
    assert (loaded.view, loaded.method, loaded.training_clips) == ("left", "truth", ["walk"])
    assert loaded.grid == priors.grid
    for pair in ARM_PAIRS:
        np.testing.assert_allclose(loaded.tables[pair], priors.tables[pair], rtol=2e-3)  # float16
    with np.load(path) as data:
        header = json.loads(str(data["header"]))
    assert header["format"] == "motion-workbench.arm-priors" and header["version"] == 1
    np.savez(tmp_path / "bad.npz", header=np.array(json.dumps({"format": "other"})))
    with pytest.raises(ValueError, match="format"):
        ArmPriors.load(tmp_path / "bad.npz")


def test_held_out_clips_are_refused():
    assert check_training_clips(["walk", "roll"]) == ["walk", "roll"]
    for held_out in ("punch", "dance_a", "dance_b"):
        with pytest.raises(ValueError, match=held_out):
            check_training_clips(["walk", held_out])


def test_feedback_learning_makes_fewer_mistakes_each_epoch():
    rng = np.random.default_rng(6)
    params = EvidenceParams()
    frames = []
    for _ in range(8):
        pose = random_pose(rng)
        evidence = frame_evidence(observation(pose), params)
        frames.append(TrainingFrame("walk", pose, PERSON, evidence))
    priors = train_by_feedback(frames, "front", factor=4.0, epochs=3)
    mistakes = priors.details["invalid_pairs_per_epoch"]
    assert mistakes[0] > 0 and mistakes[-1] < mistakes[0]
    assert priors.method == "feedback" and priors.training_clips == ["walk"]
    for table in priors.tables.values():
        assert table.sum() == pytest.approx(1.0)
    assert any(table.min() < table.max() for table in priors.tables.values())


def test_shipped_tables_load_for_every_view():
    for view, path in default_prior_paths().items():
        if not path.is_file():
            pytest.skip(f"no shipped prior table at {path}")
        priors = ArmPriors.load(path)
        assert priors.view == view and priors.method in ("truth", "feedback")
        assert not {"punch", "dance_a", "dance_b"} & set(priors.training_clips)
