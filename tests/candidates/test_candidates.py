import cv2
import numpy as np
import pytest

from plugins.candidates.detected import (
    DetectedCandidates,
    detected_candidates,
    far_borders,
    suppress_near,
)
from plugins.candidates.girdle import girdle_hypotheses, shoulder_girdle
from plugins.candidates.refine import refine_shoulder
from plugins.candidates.uniform import UniformCandidates, grid_points
from plugins.messages import Frame, Mask
from plugins.messages.candidates import HAND_SCORE
from plugins.messages.features import Face, Faces, SkinBlob, SkinBlobs
from workbench import Context


def arm_energy(shoulder, elbow, wrist, shape=(120, 160), width=6):
    energy = np.zeros(shape, np.uint8)
    cv2.line(energy, tuple(map(int, shoulder)), tuple(map(int, elbow)), 1, width)
    cv2.line(energy, tuple(map(int, elbow)), tuple(map(int, wrist)), 1, width)
    return energy


def test_girdle_puts_the_persons_left_shoulder_on_the_image_right_and_narrows_turned():
    front = shoulder_girdle((100, 50, 20, 20), "front", "face")
    turned = shoulder_girdle((100, 50, 20, 20), "left", "face")
    assert front.left[0] > 110 > front.right[0]
    assert front.left[1] == front.right[1] == pytest.approx(60 + 1.2 * 20)
    assert turned.left[0] - turned.right[0] == pytest.approx((front.left[0] - front.right[0]) * np.cos(np.pi / 4))


def test_elbow_candidate_at_the_far_end_of_the_upper_arm():
    shoulder, elbow = np.array([60.0, 40.0]), np.array([90.0, 70.0])  # upper arm 42 px at 45°
    energy = np.zeros((120, 160), np.uint8)
    cv2.line(energy, (60, 40), (90, 70), 1, 6)
    points, scores, _ = far_borders(energy, shoulder, length=60, width=8, n_angles=36)
    best = points[np.argmax(scores)]
    assert np.linalg.norm(best - elbow) <= 4
    assert scores.max() > 0.5 * 42 * 6 / (60 * 8)


def test_rectangle_longer_than_the_arm_stops_at_the_rectangle_end_along_a_straight_arm():
    shoulder = np.array([20.0, 60.0])
    energy = arm_energy(shoulder, (60, 60), (100, 60))
    points, scores, _ = far_borders(energy, shoulder, length=45, width=8, n_angles=36)
    best = points[np.argmax(scores)]
    assert best == pytest.approx([20 + 44, 60], abs=1.5)


def test_no_motion_no_elbow_candidate_and_suppression_keeps_the_best():
    points, scores, _ = far_borders(np.zeros((50, 50), np.uint8), np.array([25.0, 25.0]), 20, 6)
    assert len(points) == 0 and len(scores) == 0
    kept, kept_scores = suppress_near(np.array([[0, 0], [1, 0], [10, 0]], np.float32), np.array([0.2, 0.9, 0.5], np.float32), 3)
    assert kept.tolist() == [[1, 0], [10, 0]] and kept_scores.tolist() == pytest.approx([0.9, 0.5])


def test_detected_node_on_a_synthetic_arm():
    face = Face(x=70, y=10, w=20, h=20)
    girdle = shoulder_girdle((70, 10, 20, 20), "front", "face")
    elbow = girdle.left + np.array([20.0, 15.0])
    wrist = elbow + np.array([25.0, -5.0])
    energy = arm_energy(girdle.left, elbow, wrist, width=8)
    hand = SkinBlob(x=float(wrist[0]), y=float(wrist[1]), area=30, box=(0, 0, 6, 6), ends=((wrist[0] - 3, wrist[1]), (wrist[0] + 3, wrist[1])), score=0.8)
    far = SkinBlob(x=5, y=115, area=30, box=(2, 112, 6, 6), ends=((2, 115), (8, 115)), score=0.9)
    node = DetectedCandidates(DetectedCandidates.Params(), Context(node_id="c"))
    out = node.process(0, faces=Faces(faces=[face]), energy=Mask(mask=energy), blobs=SkinBlobs(blobs=[hand, far]))["candidates"]
    assert out.strategy == "detected"
    assert set(out.joints) == {"shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r"}
    # The assumed girdle is the best-scored shoulder; its hypotheses follow.
    shoulders = out.joints["shoulder_l"]
    assert shoulders.points[0].tolist() == pytest.approx(girdle.left.tolist())
    assert shoulders.scores[0] == 1.0 and (shoulders.scores[1:] < 1.0).all()
    assert np.linalg.norm(out.joints["elbow_l"].points - elbow, axis=1).min() <= 0.5 * np.linalg.norm(elbow - girdle.left)
    # The skin blob is the best wrist; the blob out of reach is no candidate.
    assert out.joints["wrist_l"].points[0].tolist() == pytest.approx(wrist.tolist())
    assert np.linalg.norm(out.joints["wrist_l"].points - [5, 115], axis=1).min() > 20
    empty = node.process(1, faces=Faces(), energy=Mask(mask=energy), blobs=SkinBlobs())["candidates"]
    assert all(len(j.points) == 0 for j in empty.joints.values())


def test_uniform_grid_step_and_interchangeable_type():
    assert grid_points((0, 0, 16, 8), 8).tolist() == [[0, 0], [8, 0], [16, 0], [0, 8], [8, 8], [16, 8]]
    node = UniformCandidates(UniformCandidates.Params(roi="frame", step=8), Context(node_id="u"))
    out = node.process(0, image=Frame(image=np.zeros((240, 320, 3), np.uint8)), faces=Faces(faces=[Face(x=150, y=40, w=20, h=20)]))["candidates"]
    assert out.strategy == "uniform" and len(out.joints["elbow_l"].points) == 40 * 30
    assert len(out.joints["shoulder_l"].points) == 1


def test_uniform_wrists_on_a_skin_blob_are_hands_and_every_blob_gets_one():
    node = UniformCandidates(UniformCandidates.Params(roi="frame", step=8), Context(node_id="u"))
    # A hand smaller than the grid step, between grid points: the nearest ones still mark it.
    hand = SkinBlob(x=101.5, y=61.5, area=9.0, box=(100.0, 60.0, 3.0, 3.0),
                    ends=((101.5, 60.0), (101.5, 63.0)), score=0.7)
    out = node.process(0, image=Frame(image=np.zeros((240, 320, 3), np.uint8)),
                       faces=Faces(faces=[Face(x=150, y=40, w=20, h=20)]),
                       blobs=SkinBlobs(blobs=[hand]))["candidates"]
    wrist = out.joints["wrist_l"]
    hands = wrist.points[wrist.scores > HAND_SCORE]
    assert len(hands) >= 1 and np.all(np.abs(hands - [101.5, 61.5]).max(axis=1) <= 4 + 1.5)
    np.testing.assert_allclose(wrist.scores[wrist.scores > HAND_SCORE], HAND_SCORE + 0.7)
    assert np.all(out.joints["elbow_l"].scores == 1.0)  # only wrists are hands
    np.testing.assert_array_equal(wrist.points, out.joints["elbow_l"].points)


def test_refine_moves_the_shoulder_onto_the_moving_upper_arm():
    true_shoulder, elbow = np.array([50.0, 50.0]), np.array([50.0, 90.0])
    energy = np.zeros((120, 120), np.uint8)
    cv2.line(energy, (50, 50), (50, 90), 1, 6)
    refined, coverage = refine_shoulder(energy, true_shoulder + [6.0, -4.0], elbow, width=6, radius=10)
    assert np.linalg.norm(refined - true_shoulder) <= 2.5 and coverage > 0.8


def test_girdle_hypotheses_start_upright_and_lean_about_the_head():
    girdle = shoulder_girdle((100, 50, 20, 20), "front", "face")
    head = np.array([110.0, 60.0])
    shoulders, scores = girdle_hypotheses(girdle, head)
    assert shoulders.shape == (18, 2, 2) and scores.shape == (18,)
    assert np.allclose(shoulders[0], [girdle.left, girdle.right]) and scores[0] == 1.0 and scores.max() == 1.0
    offset = girdle.left - head
    c, s = np.cos(np.radians(45)), np.sin(np.radians(45))
    leaned = head + np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]])
    assert any(np.allclose(left, leaned) for left in shoulders[:, 0])


def test_without_hypotheses_the_assumed_girdle_is_the_only_shoulder():
    girdle = shoulder_girdle((70, 10, 20, 20), "front", "face")
    energy = arm_energy(girdle.left, girdle.left + [20, 15], girdle.left + [45, 10], width=8)
    found = detected_candidates(girdle, np.array([80.0, 20.0]), energy, [], hypotheses=False)
    for side in ("l", "r"):
        points, scores = found[f"shoulder_{side}"]
        assert points.tolist() == [girdle.shoulder(side).astype(np.float32).tolist()] and scores.tolist() == [1.0]
    assert len(found["elbow_l"][0]) > 1  # motion elbows besides the hanging arm


def test_elbow_beyond_a_moving_torso_patch_is_a_candidate():
    # The torso moving beside the shoulder is the major component of the rectangle along the arm;
    # the arm's far border beyond it must still be a candidate.
    shoulder, elbow = np.array([60.0, 60.0]), np.array([60.0, 100.0])
    energy = np.zeros((160, 160), np.uint8)
    energy[56:84, 50:72] = 1  # torso patch at the shoulder, 28 rows deep
    cv2.line(energy, (60, 88), (60, 100), 1, 6)  # the upper arm's lower part, apart from it
    points, _, _ = far_borders(energy, shoulder, length=48, width=8, n_angles=36)
    assert np.linalg.norm(points - elbow, axis=1).min() <= 4  # the line's round cap and sampling


def test_wrist_from_forearm_motion_without_a_skin_blob():
    girdle = shoulder_girdle((70, 10, 20, 20), "front", "face")
    elbow = girdle.left + np.array([5.0, 24.0])
    wrist = elbow + np.array([22.0, 5.0])
    energy = arm_energy(girdle.left, elbow, wrist, width=7)
    found = detected_candidates(girdle, np.array([80.0, 20.0]), energy, [])
    assert np.linalg.norm(found["elbow_l"][0] - elbow, axis=1).min() <= 0.25 * girdle.upper_arm
    assert np.linalg.norm(found["wrist_l"][0] - wrist, axis=1).min() <= 0.25 * girdle.upper_arm
    assert len(found["wrist_l"][0]) <= 32 and len(found["elbow_l"][0]) <= 33
