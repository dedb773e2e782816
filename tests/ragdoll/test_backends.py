from __future__ import annotations

import numpy as np
import pytest

from plugins.messages import JOINTS
from plugins.ragdoll.backend import facing_camera
from plugins.ragdoll.body import BODIES, BODY_INDEX, JOINT_BODY, body_centres, rest_joints
from plugins.ragdoll.bullet import PybulletRagdoll
from plugins.ragdoll.controller import ControlSettings, PersonRagdoll
from plugins.ragdoll.planar import PymunkRagdoll, planar_axes, planar_limits
from plugins.ragdoll.rigid_track import TrackSettings
from tests.ragdoll.helpers import procrustes_mpjpe

UP = np.array([0.0, -1.0, 0.0])  # world up in an upright camera's frame
HINTS = list(JOINTS) + ["torso", "hand_l", "hand_r", "foot_l", "foot_r"]


def _hint_points(centres: np.ndarray, joints: np.ndarray, masses: np.ndarray) -> np.ndarray:
    torso = [BODY_INDEX["pelvis"], BODY_INDEX["spine"]]
    torso_centre = masses[torso] @ centres[torso] / masses[torso].sum()
    # Hand and foot hints mark the limb's end: the wrist and the ankle.
    ends = joints[[JOINTS.index(n) for n in ("wrist_l", "wrist_r", "ankle_l", "ankle_r")]]
    return np.vstack([joints, torso_centre, ends])


@pytest.fixture
def bullet():
    ragdoll = PybulletRagdoll(1.75, facing_camera(np.array([0.2, 0.1, 4.0]), UP))
    yield ragdoll
    ragdoll.close()


def test_pybullet_ragdoll_has_the_papers_17_bodies_sized_by_height(bullet):
    assert len(BODIES) == 17 and len(bullet.masses) == 17
    assert bullet.masses.sum() == pytest.approx(70.0)
    # connector links carry no real mass: the 17 bodies hold all of it
    import pybullet as p

    link_masses = [p.getDynamicsInfo(bullet.body, i, physicsClientId=bullet.client)[0]
                   for i in range(-1, p.getNumJoints(bullet.body, physicsClientId=bullet.client))]
    assert sum(m > 0.1 for m in link_masses) == 17
    assert sum(link_masses) == pytest.approx(70.0, rel=1e-3)
    _, joints = bullet.state()
    expected = facing_camera(np.array([0.2, 0.1, 4.0]), UP).to_camera(rest_joints(), 1.75)
    np.testing.assert_allclose(joints, expected, atol=1e-6)
    head_to_ankle = joints[JOINTS.index("head"), 1] - joints[JOINTS.index("ankle_l"), 1]
    assert -head_to_ankle == pytest.approx((0.935 - 0.039) * 1.75)


def test_pybullet_joints_respect_their_limits_after_random_forces(bullet):
    rng = np.random.default_rng(3)
    for _ in range(20):
        force = rng.normal(scale=60.0, size=(17, 3))
        bullet.simulate(lambda c, j, f=force: f, 8)
    bullet.simulate(lambda c, j: np.zeros((17, 3)), 48)
    angles, limits = bullet.joint_angles(), bullet.dof_limits
    assert np.ptp(angles) > 0.5  # the forces did bend it
    # Bullet's limits are stiff springs, not hard stops: allow a few degrees.
    np.testing.assert_array_less(limits[:, 0] - np.radians(5.0), angles)
    np.testing.assert_array_less(angles, limits[:, 1] + np.radians(5.0))


def test_pybullet_knee_bends_backwards_only(bullet):
    names = bullet.dof_names
    angles = np.zeros(len(names))
    angles[names.index("lower_leg_l.flexion")] = np.radians(90)
    bullet.set_joint_angles(angles)
    _, joints = bullet.state()
    forward = facing_camera(np.array([0.2, 0.1, 4.0]), UP).axes[:, 2]
    shank = joints[JOINTS.index("ankle_l")] - joints[JOINTS.index("knee_l")]
    assert np.dot(shank, forward) < -0.4  # the foot went behind the knee


def test_rays_from_a_known_pose_pull_the_pybullet_ragdoll_onto_it(bullet):
    rng = np.random.default_rng(0)
    limits = bullet.dof_limits
    bullet.set_joint_angles(0.4 * rng.uniform(limits[:, 0], limits[:, 1]) + 0.6 * np.clip(0.0, *limits.T))
    centres, truth = bullet.state()
    points = _hint_points(centres, truth, bullet.masses)
    rays = points / np.linalg.norm(points, axis=1, keepdims=True)
    follower = PybulletRagdoll(1.75, facing_camera(truth[JOINTS.index("pelvis")], UP))
    # Started at the truth's depth, as the pymunk test below: a firm start keeps the track from
    # trading that depth for a better fit of a still wrongly bent pose.
    person = PersonRagdoll(follower, UP, ControlSettings(track=TrackSettings(depth_share=0.01)), None)
    try:
        before = procrustes_mpjpe(truth, follower.state()[1])
        for _ in range(40):
            person.step(rays, HINTS, np.ones(len(HINTS)))
        _, joints = follower.state()
    finally:
        follower.close()
    off_ray = np.linalg.norm(np.cross(joints, rays[:15]), axis=1)
    assert off_ray.mean() < 0.02  # metres from their rays
    # Each joint is fixed only up to its depth along its ray; bone lengths and joint limits
    # resolve most of that, leaving a few centimetres (0.045-0.077 H over seeds 0-4).
    after = procrustes_mpjpe(truth, joints)
    assert after < 0.08 * 1.75
    assert after < 0.7 * before


def test_planar_limits_follow_the_view():
    side = planar_limits(planar_axes("sagittal", 1))
    knee = BODY_INDEX["lower_leg_l"]
    assert side[knee, 0] == pytest.approx(-np.radians(135)) and side[knee, 1] == 0.0
    mirrored = planar_limits(planar_axes("sagittal", -1))
    np.testing.assert_allclose(mirrored[knee], [0.0, np.radians(135)])
    front = planar_limits(planar_axes("frontal"))
    np.testing.assert_allclose(front[knee], 0.0)  # a knee does not bend in the frontal plane
    np.testing.assert_allclose(front[BODY_INDEX["upper_leg_l"]], np.radians([-30, 45]))


def _planar_pull(seed: int) -> tuple[float, float, float]:
    truth = PymunkRagdoll(1.75, np.array([0.2, 0.1, 4.0]))
    rng = np.random.default_rng(seed)
    force = rng.normal(scale=20.0, size=(17, 3))
    truth.simulate(lambda c, j: force, 30)
    truth.simulate(lambda c, j: np.zeros((17, 3)), 120)
    rel, limits = truth.relative_angles(), truth.limits
    assert np.all(rel > limits[:, 0] - np.radians(2)) and np.all(rel < limits[:, 1] + np.radians(2))
    centres, target = truth.state()
    points = _hint_points(centres, target, truth.masses)
    rays = points / np.linalg.norm(points, axis=1, keepdims=True)
    follower = PymunkRagdoll(1.75, np.array([0.0, 0.0, 4.0]))
    # The follower starts at the truth's depth; a firm start keeps the position track from trading
    # that depth for a better fit of a still wrongly bent pose.
    person = PersonRagdoll(follower, UP, ControlSettings(track=TrackSettings(depth_share=0.01)), None)
    before = np.linalg.norm((follower.state()[1] - target)[:, :2], axis=1).mean()
    for _ in range(30):
        person.step(rays, HINTS, np.ones(len(HINTS)))
    _, joints = follower.state()
    after = np.linalg.norm((joints - target)[:, :2], axis=1).mean()
    return before, after, procrustes_mpjpe(target, joints)


def test_rays_pull_the_pymunk_ragdoll_onto_a_known_planar_pose():
    results = np.array([_planar_pull(seed) for seed in range(4)])
    before, after, mpjpe = results.T
    assert np.all(after < 0.5 * before)
    # Ray forces optimise locally: a limb that starts bent the wrong way past a joint limit can
    # stay there (seen for 1 pose in 4 here); the others land within millimetres.
    converged = (after < 0.01) & (mpjpe < 0.01)
    assert converged.sum() >= 2


def test_prediction_forces_hold_the_ragdoll_in_a_predicted_pose_without_rays(bullet):
    from plugins.ragdoll.descriptor import canonical_pose

    names = bullet.dof_names
    angles = np.zeros(len(names))
    angles[names.index("upper_arm_l.abduction")] = np.radians(80)
    angles[names.index("upper_arm_r.abduction")] = np.radians(80)
    bullet.set_joint_angles(angles)
    _, raised = bullet.state()
    follower = PybulletRagdoll(1.75, facing_camera(np.array([0.2, 0.1, 4.0]), UP))
    person = PersonRagdoll(follower, UP, ControlSettings(), None)
    person.prediction = canonical_pose(raised, UP)
    _, rest = follower.state()
    try:
        for _ in range(40):
            person.step(np.zeros((0, 3)), [], np.zeros(0))
        _, joints = follower.state()
    finally:
        follower.close()
    # The prediction shapes the pose about the pelvis (the rays, absent here, would place it).
    pelvis = JOINTS.index("pelvis")
    error = np.linalg.norm(
        body_centres(joints - joints[pelvis]) - body_centres(raised - raised[pelvis]), axis=1
    )
    start = np.linalg.norm(
        body_centres(rest - rest[pelvis]) - body_centres(raised - raised[pelvis]), axis=1
    )
    assert error.mean() < 0.25 * start.mean()
    assert error.max() < 0.08


def test_prediction_forces_carry_no_net_force():
    from plugins.ragdoll.controller import internal_forces

    rng = np.random.default_rng(2)
    masses = rng.uniform(0.5, 20.0, 17)
    pulls = rng.normal(size=(17, 3)) * masses[:, None]
    inner = internal_forces(pulls, masses)
    np.testing.assert_allclose(inner.sum(axis=0), 0.0, atol=1e-9)
    # What is left is the pulls relative to the whole body's: each body's acceleration changes by
    # one common vector.
    shift = (pulls - inner) / masses[:, None]
    np.testing.assert_allclose(shift, np.broadcast_to(shift[0], shift.shape), atol=1e-9)


def test_point_force_matrix_is_the_hip_relative_pull_less_its_sum():
    from plugins.ragdoll.body import CENTRE_WEIGHTS
    from plugins.ragdoll.controller import internal_forces, point_force_matrix
    from plugins.ragdoll.descriptor import hip_pelvis

    rng = np.random.default_rng(3)
    masses = rng.uniform(0.5, 20.0, 17)
    joints = rng.normal(size=(15, 3))
    hipped = hip_pelvis(joints)
    pull = 300.0 * masses[:, None] * (hipped[JOINTS.index("pelvis")] - CENTRE_WEIGHTS @ hipped)
    np.testing.assert_allclose(point_force_matrix(masses, 300.0) @ joints, internal_forces(pull, masses), atol=1e-9)


def test_pymunk_batched_reads_and_forces_are_per_body():
    ragdoll = PymunkRagdoll(1.75, np.array([0.0, 0.0, 5.0]))
    ragdoll.bodies[3].angle = 0.3
    positions, angles = ragdoll._planar()
    np.testing.assert_allclose(positions, [tuple(b.position) for b in ragdoll.bodies])
    np.testing.assert_allclose(angles, [b.angle for b in ragdoll.bodies])
    push = np.zeros((17, 3))
    push[5] = [2.0, 3.0, 0.0]
    ragdoll.simulate(lambda centres, joints: push, 1)
    # The same push through pymunk's per-body API (camera y is down, pymunk's y up).
    reference = PymunkRagdoll(1.75, np.array([0.0, 0.0, 5.0]))
    reference.bodies[3].angle = 0.3
    reference.bodies[5].force = (2.0, -3.0)
    reference.space.step(reference.timestep)
    np.testing.assert_allclose(
        [tuple(b.velocity) for b in ragdoll.bodies], [tuple(b.velocity) for b in reference.bodies], atol=1e-12
    )
    assert ragdoll.bodies[5].velocity.x > 0 and ragdoll.bodies[5].velocity.y < 0
    reference.close()
    ragdoll.close()


def test_pymunk_state_is_each_body_placing_its_joints():
    # The camera map (one product per read) against pymunk's own per-body transform.
    ragdoll = PymunkRagdoll(1.75, np.array([0.3, 0.1, 5.0]), plane="frontal")
    rest = [tuple(b.position) for b in ragdoll.bodies]
    _, rest_joint_positions = ragdoll.state()
    carriers = [BODY_INDEX[JOINT_BODY.get(name, "head")] for name in JOINTS]
    offsets = [
        (joint[0] - rest[b][0], -joint[1] - rest[b][1]) for joint, b in zip(rest_joint_positions, carriers, strict=True)
    ]
    rng = np.random.default_rng(5)
    for body in ragdoll.bodies:
        body.angle = float(rng.uniform(-3.0, 3.0))
        body.position = tuple(rng.normal(size=2))
    ragdoll.translate(np.array([0.1, -0.2, 0.7]))
    centres, joints = ragdoll.state()
    np.testing.assert_allclose(centres[:, :2], [(b.position.x, -b.position.y) for b in ragdoll.bodies], atol=1e-12)
    expected = [ragdoll.bodies[b].local_to_world(o) for b, o in zip(carriers, offsets, strict=True)]
    np.testing.assert_allclose(joints[:, :2], [(p.x, -p.y) for p in expected], atol=1e-12)
    np.testing.assert_allclose(joints[:, 2], rest_joint_positions[:, 2] + 0.7, atol=1e-12)
    ragdoll.close()
