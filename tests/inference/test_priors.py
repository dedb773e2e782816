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
from plugins.inference.training import (
    TrainingFrame,
    calibrate_evidence,
    fit_logistic,
    frame_errors,
    in_girdle_frame,
    limb_groups,
    select_smoothing,
    train_by_feedback,
    train_from_truth,
)
from tests.inference.synthetic import PERSON, grid_candidates, observation, random_pose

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


def _synthetic_frames(rng, count, clip="walk", mask=None):
    frames = []
    for _ in range(count):
        pose = random_pose(rng)
        obs = observation(pose, candidates=grid_candidates(step=14), mask=mask)
        evidence = frame_evidence(obs, EvidenceParams())
        frames.append(TrainingFrame(clip, pose, PERSON, evidence))
    return frames


def test_girdle_frame_normalises_by_the_recorded_girdle_and_drops_frames_it_missed():
    rng = np.random.default_rng(3)
    frames = _synthetic_frames(rng, 3)
    narrow = {"l": np.array([[175.0, 80.0]]), "r": np.array([[145.0, 80.0]])}  # 0.75 × the width
    frames[0].evidence.observation.shoulders = narrow
    far = {"l": np.array([[230.0, 80.0]]), "r": np.array([[140.0, 80.0]])}  # left one 50 px off
    frames[1].evidence.observation.shoulders = far
    kept = in_girdle_frame([*frames, TrainingFrame("walk", frames[0].truth, PERSON)])
    assert [f.evidence for f in kept] == [frames[0].evidence, frames[2].evidence]
    assert kept[0].person.unit == pytest.approx(30.0) and kept[1].person.unit == pytest.approx(40.0)
    assert len(in_girdle_frame(frames, girdle_tolerance=None)) == 3


def test_calibration_finds_sharp_evidence_where_motion_draws_the_arms_and_little_in_noise():
    rng = np.random.default_rng(4)
    drawn = limb_groups(_synthetic_frames(rng, 4), EvidenceParams())
    _, _, fitted, flat = fit_logistic(drawn)
    assert fitted > flat + 1.0  # the drawn arms pick their true candidates
    noise = (rng.random((240, 320)) < 0.3).astype(np.uint8)
    _, _, fitted_noise, flat_noise = fit_logistic(
        limb_groups(_synthetic_frames(rng, 4, mask=noise), EvidenceParams())
    )
    # Noise still favours long limbs a little (they hold more pixels), but far less than drawn arms.
    assert fitted_noise - flat_noise < 0.7 * (fitted - flat)
    with pytest.raises(ValueError):
        fit_logistic([])


def test_calibrate_evidence_keeps_the_best_fitting_width():
    rng = np.random.default_rng(5)
    params, fits = calibrate_evidence(_synthetic_frames(rng, 3), EvidenceParams(), [0.1, 0.25])
    assert [fit["limb_width"] for fit in fits] == [0.1, 0.25]
    best = max(fits, key=lambda fit: fit["log_likelihood"])
    assert (params.limb_width, params.logistic_scale, params.logistic_offset) == (
        best["limb_width"], best["logistic_scale"], best["logistic_offset"]
    )


def test_leave_one_clip_out_scores_every_setting_on_clips_it_did_not_train_on():
    rng = np.random.default_rng(6)
    frames = _synthetic_frames(rng, 4, "walk") + _synthetic_frames(rng, 4, "run")
    settings = [(1.0, 1e-3, 0.0), (2.0, 0.1, 0.5)]
    chosen, table = select_smoothing(frames, "front", settings)
    assert [(row["smoothing"], row["floor"], row["length_mix"]) for row in table] == settings
    assert all(set(row["per_clip"]) == {"walk", "run"} for row in table)
    best = min(table, key=lambda row: row["loo_frame_error_rate"])
    assert chosen == (best["smoothing"], best["floor"], best["length_mix"])
    # The held-out clip's rate is the mean of frame_errors under priors trained without it.
    walk = train_from_truth([f for f in frames if f.clip == "run"], "front", smoothing=2.0,
                            floor=0.1, length_mix=0.5)
    assert table[1]["per_clip"]["walk"] == pytest.approx(
        float(np.mean(frame_errors([f for f in frames if f.clip == "walk"], walk)))
    )


def test_length_mix_keeps_unseen_poses_of_the_right_limb_length():
    grid = PriorGrid(x_min=-2.0, x_max=2.0, y_min=-2.0, y_max=2.0, step=0.5)
    # Every training elbow hangs one unit below its shoulder.
    shoulders = np.zeros((20, 2))
    positions = {name: shoulders for pair in ARM_PAIRS for name in pair}
    positions = {**positions, "elbow_l": np.tile([0.0, 1.0], (20, 1)), "elbow_r": np.tile([0.0, 1.0], (20, 1))}
    pair = ("shoulder_l", "elbow_l")
    raised, too_long = np.array([[0.0, -1.0]]), np.array([[0.0, -2.0]])  # never seen, either of them
    plain = ArmPriors("front", grid, histogram_priors(positions, grid, smoothing=0.5), "truth")
    mixed = ArmPriors("front", grid, histogram_priors(positions, grid, smoothing=0.5, length_mix=0.3), "truth")
    origin = np.zeros((1, 2))
    assert mixed.log_pair(pair, origin, raised) > plain.log_pair(pair, origin, raised) + 3.0
    assert mixed.log_pair(pair, origin, raised) > mixed.log_pair(pair, origin, too_long) + 3.0
    for table in mixed.tables.values():
        assert table.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError):
        histogram_priors(positions, grid, floor=0.6, length_mix=0.6)
