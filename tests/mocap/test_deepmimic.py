"""DeepMimic clips: forward kinematics against pybullet's humanoid, the clip library, resampling."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from pybullet_utils.bullet_client import BulletClient

from plugins.messages import JOINTS
from plugins.mocap import (
    ACTIONS,
    clip_names,
    humanoid_urdf_path,
    load_clip,
    pybullet_joint_states,
)
from plugins.mocap.deepmimic import SKELETON_JOINTS


@pytest.fixture(scope="module")
def humanoid():
    client = BulletClient(connection_mode=p.DIRECT)
    body = client.loadURDF(str(humanoid_urdf_path()), globalScaling=0.25)
    joints = {
        client.getJointInfo(body, j)[1].decode(): j for j in range(client.getNumJoints(body))
    }
    yield client, body, joints
    client.disconnect()


@pytest.mark.parametrize("clip", ["walk", "cartwheel", "backflip", "crawl"])
def test_forward_kinematics_matches_pybullet_urdf(humanoid, clip):
    client, body, joints = humanoid
    motion = load_clip(clip)
    positions, _ = motion.skeleton_pose()
    design = motion.joint_positions()
    for t in range(0, len(motion), max(len(motion) // 6, 1)):
        q = motion.rotations[t, 0]
        client.resetBasePositionAndOrientation(
            body, motion.root_position[t].tolist(), [q[1], q[2], q[3], q[0]]
        )
        for name, state in pybullet_joint_states(motion.rotations[t]).items():
            client.resetJointStateMultiDof(body, joints[name], state)
        for k, name in enumerate(SKELETON_JOINTS[1:], start=1):
            link_frame = np.array(client.getLinkState(body, joints[name])[4])
            np.testing.assert_allclose(positions[t, k], link_frame, atol=1e-3)
        neck = client.getLinkState(body, joints["neck"])
        head_centre = np.array(neck[4]) + np.array(
            client.multiplyTransforms([0, 0, 0], neck[5], [0, 0.175, 0], [0, 0, 0, 1])[0]
        )
        np.testing.assert_allclose(design[t, JOINTS.index("head")], head_centre, atol=1e-3)
        wrist = np.array(client.getLinkState(body, joints["left_wrist"])[4])
        np.testing.assert_allclose(design[t, JOINTS.index("wrist_l")], wrist, atol=1e-3)


def test_rest_pose_geometry():
    motion = load_clip("walk")
    rest = motion.slice(0, 1)
    rest = type(rest)(
        skeleton=rest.skeleton,
        root_position=np.zeros((1, 3)),
        rotations=np.tile([1.0, 0.0, 0.0, 0.0], (1, len(rest.skeleton.names), 1)),
        frame_time=rest.frame_time,
        action="stand",
    )
    joints = rest.joint_positions()[0]
    index = JOINTS.index
    # URDF: hips at z = ±0.339548, thigh 1.686184, shin 1.63948 (all × 0.25); right is +z.
    np.testing.assert_allclose(joints[index("hip_r")], [0, 0, 0.339548 * 0.25], atol=1e-9)
    np.testing.assert_allclose(joints[index("hip_l")], [0, 0, -0.339548 * 0.25], atol=1e-9)
    np.testing.assert_allclose(
        joints[index("ankle_l"), 1], -(1.686184 + 1.639480) * 0.25, atol=1e-9
    )
    np.testing.assert_allclose(
        joints[index("head"), 1], (0.944604 + 0.895576 + 0.7) * 0.25, atol=1e-9
    )
    heading = rest.heading()[0]
    np.testing.assert_allclose(heading, [1.0, 0.0, 0.0], atol=1e-9)


def test_library_names_and_actions():
    names = clip_names()
    assert "stand" in names
    assert set(ACTIONS) <= set(names)
    assert load_clip("dance_b").action == "dance"
    assert load_clip("getup_faceup").action == "getup"
    walk = load_clip("walk")
    assert walk.action == "walk" and walk.loops
    assert walk.frame_time == pytest.approx(0.033332)
    assert walk.joint_positions().shape == (len(walk), 15, 3)
    with pytest.raises(FileNotFoundError, match="no clip"):
        load_clip("moonwalk")


def test_stand_is_a_held_upright_frame():
    stand = load_clip("stand")
    source = load_clip("getup_facedown")
    joints = stand.joint_positions()
    assert stand.action == "stand" and len(stand) == 60
    assert stand.frame_time == pytest.approx(1 / 30)
    np.testing.assert_allclose(joints, np.repeat(joints[:1], len(stand), axis=0))
    np.testing.assert_allclose(joints[0], source.joint_positions()[-1], atol=1e-9)
    head, ankle = joints[0, JOINTS.index("head")], joints[0, JOINTS.index("ankle_l")]
    assert head[1] - ankle[1] > 1.3


def test_resample_halves_and_interpolates():
    walk = load_clip("walk")
    double = walk.resample(2 * walk.fps)
    assert len(double) == 2 * len(walk) - 1
    np.testing.assert_allclose(double.root_position[::2], walk.root_position, atol=1e-9)
    midpoint = (walk.root_position[3] + walk.root_position[4]) / 2
    np.testing.assert_allclose(double.root_position[7], midpoint, atol=1e-9)
    np.testing.assert_allclose(double.joint_positions()[::2], walk.joint_positions(), atol=1e-9)


def test_extended_walk_keeps_walking():
    walk = load_clip("walk")
    long = walk.extended(3 * len(walk))
    assert len(long) == 3 * len(walk)
    period = len(walk) - 1
    stride = walk.root_position[-1, 0] - walk.root_position[0, 0]
    assert long.root_position[period, 0] == pytest.approx(walk.root_position[0, 0] + stride, abs=0.02)
    # The capture's last frame is not exactly its first: the seam may step a little more than
    # the clip's own largest step between frames, but no more.
    own = np.linalg.norm(np.diff(walk.joint_positions(), axis=0), axis=2).max()
    steps = np.linalg.norm(np.diff(long.joint_positions(), axis=0), axis=2).max()
    assert steps < 1.2 * own
    held = load_clip("kick").extended(len(load_clip("kick")) + 5)
    np.testing.assert_allclose(held.rotations[-1], held.rotations[-6])
