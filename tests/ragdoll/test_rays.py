from __future__ import annotations

import numpy as np
import pytest

from plugins.ragdoll.rays import (
    ANCHORS,
    assumed_camera,
    choose_rays,
    initial_depth,
    initial_pelvis,
    nearest_point_on_ray,
    ray_distance,
    ray_force,
    ray_scores,
    travel_turn,
)


def test_nearest_point_on_ray_is_the_orthogonal_foot():
    d = np.array([0.0, 0.6, 0.8])
    c = np.array([1.0, 1.0, 3.0])
    p = nearest_point_on_ray(c, d)
    np.testing.assert_allclose(p, (0.6 + 2.4) * d)
    assert abs(np.dot(c - p, d)) < 1e-12


def test_points_behind_the_camera_map_to_its_centre():
    np.testing.assert_allclose(nearest_point_on_ray(np.array([0.0, 0.0, -2.0]), np.array([0.0, 0.0, 1.0])), 0.0)


def test_ray_force_points_at_the_ray_with_length_proportional_to_distance():
    d = np.array([0.0, 0.0, 1.0])
    c = np.array([[0.3, -0.4, 5.0], [0.6, -0.8, 5.0]])
    f = ray_force(c, d, gain=2.0)
    np.testing.assert_allclose(f, [[-0.6, 0.8, 0.0], [-1.2, 1.6, 0.0]])
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), 2.0 * ray_distance(c, d))
    # a centre on the ray feels nothing
    np.testing.assert_allclose(ray_force(np.array([0.0, 0.0, 3.0]), d, 5.0), 0.0)


def test_choose_rays_prefers_close_and_reliable_rays_and_uses_each_once():
    points = np.array([[0.0, 0.0, 5.0], [1.0, 0.0, 5.0]])  # foot_l, foot_r slots
    rays = np.array([[1.0, 0.0, 5.0], [0.05, 0.0, 5.0], [0.0, 0.0, 5.0]])
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    names = ["foot_l", "foot_l", "foot_l"]
    reliability = np.array([1.0, 1.0, 0.1])
    scores = ray_scores(points, ("foot_l", "foot_r"), rays, names, reliability, sigma=0.3)
    # the unreliable ray on the left foot loses to the reliable one 5 cm off; the far ray,
    # labelled left, serves the right foot (left/right swapped, as the paper's detector does)
    np.testing.assert_array_equal(choose_rays(scores), [1, 0])
    strict = ray_scores(points, ("foot_l", "foot_r"), rays, names, reliability, 0.3, swap_sides=False)
    np.testing.assert_array_equal(choose_rays(strict), [1, -1])


def test_choose_rays_without_competing_slots_gives_each_slot_its_best_ray():
    rng = np.random.default_rng(0)
    scores = np.full((6, 15), -np.inf)
    owner = rng.integers(0, 5, size=15)  # slot 5 has no ray of its name
    scores[owner, np.arange(15)] = rng.random(15)
    expected = [int(np.argmax(scores[s])) if np.any(owner == s) else -1 for s in range(6)]
    assert choose_rays(scores).tolist() == expected


def test_choose_rays_rejects_rays_below_the_minimum_score():
    assert choose_rays(np.array([[0.001, -np.inf]]), min_score=0.01).tolist() == [-1]


def test_initial_depth_from_apparent_height_and_focal_length():
    assert initial_depth(350.0, 1000.0, 1.75) == pytest.approx(5.0)
    camera = assumed_camera(640, 480)
    pelvis = initial_pelvis(camera, np.zeros((0, 2)), (300.0, 200.0, 80.0, 224.0), 1.75, 9.0)
    assert pelvis[2] == pytest.approx(640 * 1.75 / 224.0)
    assert pelvis[1] > 0.0  # below the image centre: y down


def test_travel_turn_turns_toward_horizontal_motion_within_its_limit():
    up = np.array([0.0, -1.0, 0.0])  # camera frame: y down
    forward = np.array([0.0, 0.0, -1.0])  # facing the camera
    sideways = np.array([1.0, 0.3, 0.0])  # the vertical part of a velocity does not count
    quarter = travel_turn(forward, sideways, up, np.pi)
    assert abs(abs(quarter) - np.pi / 2) < 1e-9
    assert travel_turn(forward, sideways, up, 0.1) == pytest.approx(0.1 * np.sign(quarter))
    assert travel_turn(forward, -sideways, up, np.pi) == pytest.approx(-quarter)
    assert travel_turn(forward, 2.0 * forward, up, 0.5) == 0.0


def test_hand_and_foot_hints_pull_the_wrist_and_ankle():
    assert ANCHORS["hand_l"].joint == "wrist_l" and ANCHORS["foot_r"].joint == "ankle_r"
    assert ANCHORS["hand_l"].bodies == ANCHORS["wrist_l"].bodies
