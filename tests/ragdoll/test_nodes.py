from __future__ import annotations

import numpy as np

from plugins.messages import JOINTS, BodyPart, BodyPartHints, Joint2D, Person2D, PersonHints
from plugins.ragdoll.body import body_centres
from plugins.ragdoll.nodes import PybulletRagdollNode, PymunkRagdollNode
from plugins.ragdoll.rays import assumed_camera
from workbench import Context
from workbench.foxglove import SceneUpdate


def _hints(frame: int, walk: np.ndarray, people: list[int]) -> BodyPartHints:
    camera = assumed_camera(640, 480)
    out = []
    for pid in people:
        j = walk[frame % len(walk)] + np.array([1.2 * pid - 0.6, 0.0, 0.0])
        px = camera.project(camera.to_camera(j + np.array([0.0, -1.0, -5.0])))
        out.append(PersonHints(id=pid, parts=[BodyPart(name=n, x=float(x), y=float(y)) for n, (x, y) in zip(JOINTS, px, strict=True)]))
    return BodyPartHints(frame=frame, people=out)


def test_two_people_get_two_ragdolls_with_their_own_labels_and_unseen_ones_go(tmp_path):
    from plugins.mocap import load_clip

    walk = load_clip("walk").resample(30.0).joint_positions()
    for node_type in (PybulletRagdollNode, PymunkRagdollNode):
        params = node_type.Params(cache_dir=str(tmp_path), actions=["stand", "walk", "run"], max_unseen=2)
        node = node_type(params, Context(node_id="ragdoll"))
        try:
            for frame in range(12):
                out = node.process(frame, hints=_hints(frame, walk, [0, 1]))
            assert sorted(p.id for p in out["pose3d"].people) == [0, 1]
            assert sorted(a.id for a in out["action"].people) == [0, 1]
            assert {a.label for a in out["action"].people} <= {"stand", "walk", "run"}
            assert isinstance(out["scene"], SceneUpdate) and len(out["scene"].entities) == 2
            left, right = (np.array([[j.x, j.y, j.z] for j in p.joints.values()]) for p in out["pose3d"].people)
            assert left[:, 0].mean() < right[:, 0].mean()  # each ragdoll followed its own person
            assert set(out["pose3d"].people[0].joints) == set(JOINTS)
            for frame in range(12, 16):
                out = node.process(frame, hints=_hints(frame, walk, [1]))
            assert list(node.people) == [1]
        finally:
            node.close()


def _first_frame_misfit(node_type: type, settle: int, cache_dir: str) -> float:
    """RMS pixels between a runner's hints and the ragdoll's joints after its first frame (centred)."""
    from plugins.hints.simulated import person_geometry
    from plugins.mocap import load_clip

    run = load_clip("run").resample(30.0).joint_positions()
    camera = assumed_camera(640, 480)
    node = node_type(node_type.Params(cache_dir=cache_dir, actions=["stand", "walk", "run"], settle=settle),
                     Context(node_id="ragdoll"))
    hints = _hints(3, run, [0])
    # The person's box, as every detector in the pipelines gives it: the track starts there.
    shown_joints = {part.name: Joint2D(x=part.x, y=part.y) for part in hints.people[0].parts}
    geometry = person_geometry(Person2D(joints=shown_joints))
    assert geometry is not None
    hints.people[0].box = tuple(float(v) for v in geometry[1])
    try:
        person = node.process(0, hints=hints)["pose3d"].people[0]
    finally:
        node.close()
    seen = camera.project(np.array([[j.x, j.y, j.z] for j in person.joints.values()]))
    shown = {part.name: (part.x, part.y) for part in hints.people[0].parts}
    error = np.array([xy - shown[name] for name, xy in zip(person.joints, seen, strict=True)])
    error -= error.mean(axis=0)
    return float(np.sqrt(np.mean(np.sum(error**2, axis=1))))


def test_a_ragdoll_takes_the_persons_pose_on_its_first_frame(tmp_path):
    # The rest pose is a standing person's; settling passes on the first frame (time frozen)
    # bring it to the runner's before the track starts, held at the box's place and depth.
    # Measured: pybullet 26.2 → 22.5 px,
    # pymunk 19.9 → 8.9 px.
    for node_type in (PybulletRagdollNode, PymunkRagdollNode):
        settled = _first_frame_misfit(node_type, 5, str(tmp_path))
        assert settled < 0.9 * _first_frame_misfit(node_type, 0, str(tmp_path))


def test_a_labels_confidence_is_the_share_of_its_speeds_spread():
    from scipy.stats import norm

    from plugins.ragdoll.controller import SPEED_EDGES, speed_and_spread, speed_cells

    sure = speed_cells(2.1, 0.01)[1]
    assert sure.max() > 0.99
    # An unsure speed spreads over the cells; folded at rest, the first cell holds both tails.
    unsure = speed_cells(0.0, 1.0)[1]
    np.testing.assert_allclose(unsure[0], 2 * norm.cdf(SPEED_EDGES[1]) - 1)
    np.testing.assert_allclose(unsure.sum(), 1.0)
    assert unsure.max() < 0.25
    # The speed's spread is the velocity's along the travel; across it, nothing (to first order).
    speed, spread = speed_and_spread(lambda v: float(np.linalg.norm(v[:2])), np.array([2.0, 0.0, 0.0]),
                                     np.diag([0.25, 9.0, 9.0]))
    assert speed == 2.0 and abs(spread - 0.5) < 1e-4


def test_the_upright_pull_is_a_torque_that_raises_a_tilted_trunk():
    from plugins.ragdoll.body import body_masses, rest_joints
    from plugins.ragdoll.controller import upright_force_matrix

    from .helpers import swing

    masses = body_masses(70.0)
    up = np.array([0.0, 1.0, 0.0])
    joints = rest_joints() * 1.75
    trunk = ["head", "neck", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r"]
    swing(joints, "pelvis", trunk, 0.5, axis=(0.0, 0.0, 1.0))  # 29° sideways about the pelvis
    forces = upright_force_matrix(masses, 50.0) @ (joints @ (np.eye(3) - np.outer(up, up)))
    centres = body_centres(joints)
    torque = np.cross(centres - centres.mean(axis=0), forces).sum(axis=0)
    assert np.allclose(forces.sum(axis=0), 0.0)  # it never moves the ragdoll off its rays
    assert torque[2] < 0.0  # against the tilt's +z turn
    upright = upright_force_matrix(masses, 50.0) @ (rest_joints() * 1.75 @ (np.eye(3) - np.outer(up, up)))
    assert np.allclose(upright, 0.0)


def _track_updates_after_a_frame(spine_flexion_deg: float, max_tilt_deg: float = 60.0) -> int:
    from plugins.ragdoll.backend import facing_camera
    from plugins.ragdoll.bullet import PybulletRagdoll
    from plugins.ragdoll.controller import ControlSettings, PersonRagdoll
    from plugins.ragdoll.rays import ANCHORS

    up = np.array([0.0, -1.0, 0.0])  # the camera frame's up (OpenCV: y down)
    ragdoll = PybulletRagdoll(1.75, facing_camera(np.array([0.0, 0.0, 5.0]), up))
    try:
        angles = ragdoll.joint_angles()
        angles[ragdoll.dof_names.index("spine.flexion")] = np.radians(spine_flexion_deg)
        ragdoll.set_joint_angles(angles)
        person = PersonRagdoll(ragdoll, up, ControlSettings(settle=0, max_trunk_tilt_deg=max_tilt_deg), None)
        _, joints = ragdoll.state()
        names = [n for n in JOINTS if n in ANCHORS]
        seen = joints[[JOINTS.index(n) for n in names]] + np.array([0.3, 0.0, 0.0])
        person.step(seen / np.linalg.norm(seen, axis=1, keepdims=True), names, np.ones(len(names)))
        return person.track.updates
    finally:
        ragdoll.close()


def test_a_folded_ragdolls_rays_do_not_move_its_track():
    # A trunk folded past 60° (pybullet's spine at its flexion limit) fits the rays' extent only
    # nearer the camera; the track would follow it in. Upright, the same rays update it.
    assert _track_updates_after_a_frame(0.0) == 1
    assert _track_updates_after_a_frame(80.0) == 0
    assert _track_updates_after_a_frame(80.0, max_tilt_deg=180.0) == 1  # the rays were there
