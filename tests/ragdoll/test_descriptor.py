from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from plugins.messages import JOINTS
from plugins.ragdoll.body import stature
from plugins.ragdoll.descriptor import (
    BONES,
    canonical_pose,
    heading_frame,
    hip_centre,
    mirror_canonical,
    pose_descriptor,
    seen_speed,
    temporal_descriptor,
    travel_speed,
)
from tests.ragdoll.helpers import synthetic_clip

POSE = synthetic_clip("stride", frames=8)[2]


@settings(max_examples=40, deadline=None)
@given(
    shift=st.tuples(*[st.floats(-10, 10)] * 3),
    scale=st.floats(0.2, 5.0),
    heading=st.floats(-np.pi, np.pi),
)
def test_descriptor_ignores_position_size_and_heading(shift, scale, heading):
    turn = Rotation.from_rotvec([0.0, heading, 0.0]).as_matrix()
    moved = scale * POSE @ turn.T + np.array(shift)
    np.testing.assert_allclose(pose_descriptor(moved), pose_descriptor(POSE), atol=1e-9)


def test_descriptor_in_the_camera_frame_equals_the_world_frame_one():
    # An upright OpenCV camera looking along world −z: world y-up is camera y-down.
    camera = POSE * np.array([1.0, -1.0, -1.0]) + np.array([0.3, 0.2, 6.0])
    np.testing.assert_allclose(pose_descriptor(camera, up=np.array([0.0, -1.0, 0.0])), pose_descriptor(POSE), atol=1e-12)


def test_descriptor_sees_lean_and_limb_angles():
    lean = Rotation.from_rotvec([0.4, 0.0, 0.0]).as_matrix()
    assert np.linalg.norm(pose_descriptor(POSE @ lean.T) - pose_descriptor(POSE)) > 0.5
    other = synthetic_clip("stride", frames=8)[0]
    assert np.linalg.norm(pose_descriptor(other) - pose_descriptor(POSE)) > 0.5


def test_descriptor_is_bone_unit_vectors():
    d = pose_descriptor(POSE).reshape(len(BONES), 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)


def test_descriptor_ignores_where_a_skeleton_puts_its_pelvis_joint():
    # A capture's root sits between the hips, the ragdoll's lumbosacral joint above them: the
    # same pose must give the same descriptor either way.
    raised = POSE.copy()
    raised[JOINTS.index("pelvis"), 1] += 0.08
    np.testing.assert_allclose(pose_descriptor(raised), pose_descriptor(POSE), atol=1e-12)
    np.testing.assert_allclose(canonical_pose(raised), canonical_pose(POSE), atol=1e-12)


def test_mirror_of_a_mirror_is_the_pose():
    c = canonical_pose(POSE)
    np.testing.assert_allclose(mirror_canonical(mirror_canonical(c)), c)
    assert not np.allclose(mirror_canonical(c), c)


def test_temporal_descriptor_stacks_and_differences_previous_frames():
    d = np.arange(8.0).reshape(4, 2)
    stacked = temporal_descriptor(d, 2, "stack")
    np.testing.assert_array_equal(stacked[2], [4, 5, 2, 3])
    np.testing.assert_array_equal(stacked[0], [0, 1, 0, 1])
    velocity = temporal_descriptor(d, 3, "velocity", weight=0.5)
    np.testing.assert_array_equal(velocity[3], [6, 7, 1, 1, 2, 2])
    np.testing.assert_array_equal(temporal_descriptor(d, 1), d)


def test_travel_speed_is_horizontal_statures_per_second_and_ignores_the_bob():
    t = np.arange(30)
    # 1.5 m/s forward at 30 fps, with a 5 cm vertical bob twice per second.
    hips = np.column_stack([1.5 * t / 30, 0.9 + 0.05 * np.sin(2 * np.pi * 2 * t / 30), 0 * t])
    speed = travel_speed(hips, np.full(30, 1.5), 30.0, 12)
    np.testing.assert_allclose(speed, 1.0, atol=1e-9)
    # Camera-frame hips (y down) give the same, and so does a person twice the size twice as fast.
    down = hips * [1.0, -1.0, 1.0]
    np.testing.assert_allclose(travel_speed(2 * down, np.full(30, 3.0), 30.0, 12, np.array([0, -1.0, 0])), speed)
    assert travel_speed(hips[:1], np.ones(1), 30.0, 12).tolist() == [0.0]


def test_seen_speed_discounts_a_far_persons_depth_but_not_their_sideways_travel():
    up = np.array([0.0, -1.0, 0.0])  # camera frame, y down
    for depth in (3.0, 30.0):
        where = np.array([0.0, 0.3, depth])
        sideways, towards = np.array([1.5, 0.2, 0.0]), np.array([0.0, 0.2, -1.5])
        truth = seen_speed(where, sideways, 1.75, up)
        assert truth == pytest.approx(1.5 / 1.75)  # horizontal only: the bob is left out
        # Across the rays the camera sees travel as it is, at any distance.
        assert seen_speed(where, sideways, 1.75, up, sight_scale=0.07) == pytest.approx(truth)
        angular = 1.75 / np.linalg.norm(where)
        kept = angular**2 / (angular**2 + 0.07**2)
        assert seen_speed(where, towards, 1.75, up, sight_scale=0.07) == pytest.approx(truth * kept)
        # Near (3 m) the depth keeps nearly all of its travel, far (30 m) well under half.
        assert kept > 0.95 if depth < 10 else kept < 0.45


def test_the_per_pose_forms_equal_the_textbook_ones():
    # heading_frame, hip_centre and stature are written for numpy's per-call cost on one pose.
    rng = np.random.default_rng(4)
    joints = rng.normal(size=(6, 15, 3))
    up = np.array([0.1, -2.0, 0.3])
    frame = heading_frame(joints, up)
    np.testing.assert_allclose(frame[..., 2], np.cross(frame[..., 0], frame[..., 1]), atol=1e-15)
    np.testing.assert_allclose(np.einsum("...ji,...jk->...ik", frame, frame), np.broadcast_to(np.eye(3), frame.shape), atol=1e-12)
    i = JOINTS.index
    np.testing.assert_array_equal(hip_centre(joints), joints[:, [i("hip_l"), i("hip_r")]].mean(axis=1))
    bones = [("head", "neck"), ("neck", "pelvis"), ("hip_l", "knee_l"), ("knee_l", "ankle_l"),
             ("hip_r", "knee_r"), ("knee_r", "ankle_r")]
    lengths = [np.linalg.norm(joints[:, i(a)] - joints[:, i(b)], axis=-1) for a, b in bones]
    expected = lengths[0] + lengths[1] + 0.5 * (lengths[2] + lengths[3] + lengths[4] + lengths[5])
    np.testing.assert_allclose(stature(joints), expected, rtol=1e-15)
    np.testing.assert_allclose(stature(joints[0]), expected[0], rtol=1e-15)
