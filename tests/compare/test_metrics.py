"""The pure metric cores, on answers known by hand."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

from plugins.metrics import action, iterations, keypoints, overlay, pose2d, pose3d, speed
from plugins.metrics.pose2d import normalised_errors, pck, upper_arm_reference, wrong_rows
from plugins.metrics.pose3d import aligned_mpjpe, body_height, similarity_align

CROSS = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])


def rotation(axis: str, degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    i, j = {"x": (1, 2), "y": (0, 2), "z": (0, 1)}[axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


@pytest.mark.parametrize("module", [pose2d, pose3d, action, speed, keypoints, overlay, iterations])
def test_docstring_examples(module):
    assert doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE).failed == 0


def test_procrustes_recovers_a_known_similarity():
    truth = np.array([[0.0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3], [1, 1, 1]])
    r = rotation("z", 30) @ rotation("x", -50)
    predicted = 2.5 * truth @ r.T + [4.0, -1.0, 7.0]

    aligned, scale, rot, _ = similarity_align(predicted, truth)

    assert scale == pytest.approx(1 / 2.5)
    assert rot == pytest.approx(r.T)
    assert aligned == pytest.approx(truth)


def test_procrustes_leaves_the_error_no_similarity_explains():
    # x stretched by 2: s minimises 2(2s−1)² + 2(s−1)², so s = 0.6, residuals 0.2, 0.2, 0.4, 0.4.
    stretched = CROSS * [2.0, 1.0, 1.0]
    moved = 3.0 * stretched @ rotation("y", 75).T + [1.0, 2.0, 3.0]

    assert similarity_align(stretched, CROSS)[1] == pytest.approx(0.6)
    assert aligned_mpjpe(stretched, CROSS) == pytest.approx(0.3)
    assert aligned_mpjpe(moved, CROSS) == pytest.approx(0.3)


def test_procrustes_never_reflects():
    mirrored = CROSS * [1.0, 1.0, -1.0] + [[0, 0, 0.5], [0, 0, 0.5], [0, 0, -0.5], [0, 0, -0.5]]
    _, _, rot, _ = similarity_align(mirrored, CROSS + [[0, 0, 0.5], [0, 0, 0.5], [0, 0, -0.5], [0, 0, -0.5]])

    assert np.linalg.det(rot) == pytest.approx(1.0)


def test_body_height_is_the_head_to_ankle_chain():
    names = ["head", "neck", "pelvis", "hip_l", "knee_l", "ankle_l", "hip_r", "knee_r", "ankle_r"]
    standing = np.array([
        [0, 1.7, 0], [0, 1.5, 0], [0, 1.0, 0],
        [0.1, 1.0, 0], [0.1, 0.5, 0], [0.1, 0.0, 0],
        [-0.1, 1.0, 0], [-0.1, 0.6, 0], [-0.1, 0.2, 0],
    ])

    # trunk 0.2 + 0.5, legs 1.0 and 0.8 → 0.7 + 0.9
    assert body_height(standing, names) == pytest.approx(1.6)


def test_a_side_without_an_upper_arm_borrows_the_other():
    names = ["shoulder_l", "elbow_l", "wrist_l", "shoulder_r", "wrist_r"]
    truth = np.array([[[0, 0], [0, 30], [0, 60], [50, 0], [50, 40]]], dtype=float)

    assert upper_arm_reference(truth, names).tolist() == [[30.0] * 5]


def test_a_missing_prediction_is_wrong_and_a_missing_truth_is_not_counted():
    truth = np.array([[[0.0, 0.0], [10.0, 0.0], [np.nan, np.nan]]])
    predicted = np.array([[[1.0, 0.0], [np.nan, np.nan], [3.0, 3.0]]])

    errors = normalised_errors(predicted, truth, np.full((1, 3), 10.0))

    assert errors[0, 0] == pytest.approx(0.1)
    assert errors[0, 1] == np.inf
    assert np.isnan(errors[0, 2])
    assert pck(errors).tolist()[:2] == [1.0, 0.0]
    assert wrong_rows(errors).tolist() == [1.0]


def test_a_joint_exactly_on_the_threshold_is_right():
    errors = normalised_errors(
        np.array([[[5.0, 0.0]]]), np.array([[[0.0, 0.0]]]), np.array([[10.0]])
    )

    assert pck(errors, 0.5).tolist() == [1.0]
