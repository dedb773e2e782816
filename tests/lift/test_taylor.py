"""Taylor's orthographic reconstruction: project known skeletons, recover them."""

from __future__ import annotations

import numpy as np
import pytest

from plugins.lift.taylor import (
    BONE_FRACTIONS,
    bone_lengths,
    depth_change,
    minimum_scale,
    reconstruct,
)
from plugins.messages import Joint2D, Person2D, Pose2D
from workbench import Context

TREE = {bone: f for bone, f in BONE_FRACTIONS.items() if bone != ("shoulder_l", "shoulder_r")}


def random_skeleton(rng, height=1.75, root=(0.2, -0.3, 4.0)):
    lengths = {bone: f * height for bone, f in TREE.items()}
    points = {"neck": np.array(root, dtype=float)}
    for (parent, child), length in lengths.items():
        direction = rng.normal(size=3)
        points[child] = points[parent] + length * direction / np.linalg.norm(direction)
    return points, lengths


def project(points, scale):
    return {name: scale * p[:2] for name, p in points.items()}


def test_depth_change_is_eq_17():
    assert depth_change(np.array([3.0, 4.0]), length=10.0, scale=1.0) == pytest.approx(np.sqrt(75))
    assert depth_change(np.array([30.0, 40.0]), length=10.0, scale=5.0) == pytest.approx(0.0)


def test_minimum_scale_is_the_tightest_bone():
    points = {"a": np.array([0.0, 0.0]), "b": np.array([30.0, 40.0]), "c": np.array([0.0, 10.0])}
    lengths = {("a", "b"): 0.5, ("a", "c"): 0.5}
    assert minimum_scale(points, lengths) == pytest.approx(100.0)


@pytest.mark.parametrize("seed", range(5))
def test_recovers_a_projected_skeleton_given_the_truth_as_previous_frame(seed):
    points, lengths = random_skeleton(np.random.default_rng(seed))
    result = reconstruct(project(points, 250.0), lengths, scale=250.0, reference_depth=4.0,
                         previous=points)
    for name, true in points.items():
        expected = true - points["neck"] + [0.0, 0.0, 4.0]
        np.testing.assert_allclose(result.points[name], expected, atol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_without_a_previous_frame_every_bone_is_right_up_to_its_sign(seed):
    points, lengths = random_skeleton(np.random.default_rng(10 + seed))
    result = reconstruct(project(points, 250.0), lengths, scale=250.0)
    for (parent, child), length in lengths.items():
        got = result.points[child] - result.points[parent]
        true = points[child] - points[parent]
        np.testing.assert_allclose(got[:2], true[:2], atol=1e-9)
        assert abs(got[2]) == pytest.approx(abs(true[2]), abs=1e-9)
        assert np.linalg.norm(got) == pytest.approx(length)


def test_the_minimum_scale_is_exact_when_one_bone_is_parallel_to_the_image():
    points, lengths = random_skeleton(np.random.default_rng(3))
    # Turn the forearm parallel to the image plane and make it the most telling bone.
    points["wrist_l"] = points["elbow_l"] + lengths[("elbow_l", "wrist_l")] * np.array([1.0, 0, 0])
    for name in ("head", "shoulder_r", "elbow_r", "wrist_r", "pelvis", "hip_l", "hip_r", "knee_l",
                 "knee_r", "ankle_l", "ankle_r"):
        points.pop(name)
    arm = {b: lengths[b] for b in (("neck", "shoulder_l"), ("shoulder_l", "elbow_l"),
                                   ("elbow_l", "wrist_l"))}
    for (parent, child), length in arm.items():
        if child != "wrist_l":
            d = points[child] - points[parent]
            d[2] = abs(d[2]) + length  # steep in depth: short in the image
            points[child] = points[parent] + length * d / np.linalg.norm(d)
    points["wrist_l"] = points["elbow_l"] + arm[("elbow_l", "wrist_l")] * np.array([1.0, 0, 0])
    result = reconstruct(project(points, 180.0), arm)
    assert result.scale == pytest.approx(180.0)


def test_hinge_limit_refuses_a_forearm_folded_back():
    # The forearm's projection retraces the upper arm's: one depth sign folds it back onto the
    # upper arm (180°). A previous frame favouring that sign must lose to the joint limit.
    lengths = {("shoulder_l", "elbow_l"): 0.3, ("elbow_l", "wrist_l"): 0.3}
    points = {"shoulder_l": np.array([0.0, 0.0]), "elbow_l": np.array([0.0, 10.0]),
              "wrist_l": np.array([0.0, 0.0])}
    folded_before = {"shoulder_l": np.array([0.0, 0.0, 3.0]), "elbow_l": np.array([0.0, 0.1, 2.72]),
                     "wrist_l": np.array([0.0, 0.0, 3.0])}
    result = reconstruct(points, lengths, scale=100.0, root="shoulder_l", previous=folded_before)
    upper = result.points["elbow_l"] - result.points["shoulder_l"]
    lower = result.points["wrist_l"] - result.points["elbow_l"]
    angle = np.degrees(np.arccos(upper @ lower / np.linalg.norm(upper) / np.linalg.norm(lower)))
    assert angle <= 160.0


def test_node_lifts_arms_and_girdle_and_emits_a_scene():
    from plugins.lift.nodes import TaylorLifter

    node = TaylorLifter(TaylorLifter.Params(height=1.75), Context(node_id="lift"))
    joints = {"shoulder_l": (180, 80), "shoulder_r": (140, 80), "elbow_l": (190, 110),
              "elbow_r": (130, 110), "wrist_l": (200, 135), "wrist_r": (120, 135)}
    pose = Pose2D(people=[Person2D(joints={k: Joint2D(x=x, y=y) for k, (x, y) in joints.items()})])
    out = node.process(0, pose2d=pose)
    person = out["pose3d"].people[0]
    assert set(person.joints) == set(joints)
    lengths = bone_lengths(1.75)
    left = np.array([[person.joints[j].x, person.joints[j].y, person.joints[j].z]
                     for j in ("shoulder_l", "elbow_l")])
    assert np.linalg.norm(left[1] - left[0]) == pytest.approx(lengths[("shoulder_l", "elbow_l")])
    entity = out["scene"].entities[0]
    assert len(entity.spheres) == 6 and entity.lines
    empty = node.process(1, pose2d=Pose2D())
    assert empty["pose3d"].people == [] and empty["scene"].entities == []
