from __future__ import annotations

import numpy as np

from plugins.ragdoll.rigid_track import RigidTrack, TrackSettings, bundle_information

# A person's anchors around their hips (metres): head, feet, hands, shoulders.
OFFSETS = np.array([
    [0.0, -0.75, 0.0], [0.1, 0.85, 0.0], [-0.1, 0.85, 0.05], [0.25, 0.1, 0.0], [-0.25, 0.1, 0.0],
    [0.2, -0.45, 0.0], [-0.2, -0.45, 0.0],
])


def _rays(hips: np.ndarray, rng: np.random.Generator, angle: float) -> np.ndarray:
    points = hips + OFFSETS
    rays = points / np.linalg.norm(points, axis=1, keepdims=True)
    rays = rays + rng.normal(scale=angle, size=rays.shape)
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def test_bundle_information_recovers_a_shift_and_is_weakest_along_the_rays():
    hips = np.array([0.3, -0.2, 6.0])
    rays = _rays(hips, np.random.default_rng(0), 0.0)
    info, target = bundle_information(OFFSETS, rays, np.ones(len(OFFSETS)), 0.002)
    np.testing.assert_allclose(np.linalg.solve(info, target), hips, atol=1e-9)
    # Sideways the rays are sure to ~mm, along them (the depth) an order of magnitude less so.
    stiffness = np.linalg.eigvalsh(info)
    sight = hips / np.linalg.norm(hips)
    assert sight @ info @ sight < 0.05 * stiffness[-1]
    # A misfit (points that no shift puts on their rays) weakens the whole bundle.
    bent = OFFSETS + np.random.default_rng(1).normal(scale=0.05, size=OFFSETS.shape)
    worse, _ = bundle_information(bent, rays, np.ones(len(OFFSETS)), 0.002)
    assert np.trace(worse) < 0.5 * np.trace(info)


def _approach(start_depth: float, angle: float, frames: int = 60) -> RigidTrack:
    """A person running at 3.4 m/s toward a 30 fps camera, seen with ``angle`` ray noise."""
    rng = np.random.default_rng(2)
    velocity = np.array([0.0, 0.0, -3.4])
    start = np.array([0.2, -0.3, start_depth])
    track = RigidTrack(start * 1.1, 1 / 30, TrackSettings(angle=angle))  # 10% too far, as a box says
    for f in range(frames):
        track.predict()
        track.update(OFFSETS, _rays(start + velocity * f / 30, rng, angle), np.ones(len(OFFSETS)))
    return track


def test_track_follows_an_approach_without_lag():
    track = _approach(11.0, 0.002)
    truth = np.array([0.2, -0.3, 11.0]) + np.array([0.0, 0.0, -3.4]) * 59 / 30
    assert np.linalg.norm(track.position - truth) < 0.1
    np.testing.assert_allclose(track.velocity, [0.0, 0.0, -3.4], atol=0.5)
    assert track.updates == 60


def test_a_far_persons_depth_velocity_stays_uncertain():
    near, far = _approach(11.0, 0.002, 20), _approach(40.0, 0.002, 20)
    assert np.sqrt(far.covariance[5, 5]) > 3 * np.sqrt(near.covariance[5, 5])
    # Sideways both are sure.
    assert np.sqrt(far.covariance[3, 3]) < 0.5


def test_a_frame_without_rays_only_coasts():
    track = RigidTrack(np.array([0.0, 0.0, 5.0]), 0.1)
    track.state[3:] = [1.0, 0.0, 0.0]
    before = np.trace(track.covariance)
    track.predict()
    track.update(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    np.testing.assert_allclose(track.position, [0.1, 0.0, 5.0])
    assert np.trace(track.covariance) > before and track.updates == 0


def test_a_new_tracks_speed_is_not_held_at_rest():
    # The velocity prior's mean is rest; with a std up to a sprint, five frames of a far runner
    # (11 m, 2 px at f = 283 px) already carry the speed, on average over the rays' noise. With
    # the earlier 6 m/s the mean was 2.7 m/s: the run read as a walk (notes/paper001.md, round 6).
    velocity, start = np.array([0.0, 0.0, -3.4]), np.array([0.2, -0.3, 11.0])
    read = []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        track = RigidTrack(start * 1.1, 1 / 30, TrackSettings(angle=0.007))
        for f in range(6):
            track.predict()
            track.update(OFFSETS, _rays(start + velocity * f / 30, rng, 0.007), np.ones(len(OFFSETS)))
        read.append(track.velocity[2])
    assert abs(np.mean(read) - velocity[2]) < 0.3
