"""The rendered benchmark: pixel-exact projection, truth on the body, views, people, recordings."""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import pybullet as p
import pytest
from pybullet_utils.bullet_client import BulletClient

from plugins.dataset import DatasetCommand, RenderedSource, render_clip
from plugins.dataset.commands import read_truth
from plugins.dataset.placement import intrinsics, look_at
from plugins.dataset.render import SKIN, projection_matrix, view_matrix
from plugins.messages import JOINTS, Camera
from workbench import Context

SIZE = (160, 120)


def test_projection_puts_a_point_at_its_pixel():
    client = BulletClient(connection_mode=p.DIRECT)
    try:
        shape = client.createVisualShape(p.GEOM_SPHERE, radius=0.06)
        centre = np.array([0.0, 1.0, 0.0])
        ball = client.createMultiBody(baseVisualShapeIndex=shape, basePosition=centre.tolist())
        size = (320, 240)
        fx, fy, cx, cy = intrinsics(size, 40.0)
        rotation, translation = look_at(np.array([2.5, 1.6, 1.0]), np.array([0.0, 1.0, 0.0]))
        camera = Camera(width=size[0], height=size[1], fx=fx, fy=fy, cx=cx, cy=cy,
                        rotation=rotation, translation=translation)
        _, _, _, _, seg = client.getCameraImage(
            *size, viewMatrix=view_matrix(camera).T.ravel().tolist(),
            projectionMatrix=projection_matrix(camera).T.ravel().tolist(),
            renderer=p.ER_TINY_RENDERER,
        )
        v, u = np.nonzero(np.asarray(seg).reshape(size[1], size[0]) == ball)
        expected = camera.project(camera.to_camera(centre[None]))[0]
        assert len(u) > 100
        # On the optical axis a sphere's image is a disc centred on its centre's projection.
        assert abs(u.mean() - expected[0]) < 0.1 and abs(v.mean() - expected[1]) < 0.1
    finally:
        client.disconnect()


@pytest.fixture(scope="module")
def walk_frames():
    return list(render_clip("walk", size=SIZE, frames=12))


def test_visible_joints_lie_on_the_rendered_body(walk_frames):
    seen = 0
    for frame in walk_frames:
        mask = frame.person_mask
        for (x, y), visible in zip(frame.joints_2d[0], frame.visible[0], strict=True):
            if visible:
                u, v = int(round(x)), int(round(y))
                assert mask[max(v - 1, 0) : v + 2, max(u - 1, 0) : u + 2].max() == 1
                seen += 1
    assert seen > 0.7 * len(walk_frames) * len(JOINTS)


def test_head_and_hands_are_skin_and_the_body_is_clothed(walk_frames):
    frame = walk_frames[0]
    head = frame.joints_2d[0, JOINTS.index("head")]
    pixel = frame.image[int(round(head[1])), int(round(head[0]))].astype(float)
    skin_bgr = np.array(SKIN[::-1]) * 255
    cosine = pixel @ skin_bgr / np.linalg.norm(pixel) / np.linalg.norm(skin_bgr)
    assert cosine > 0.99  # skin hue, whatever the shading
    pelvis, neck = frame.joints_2d[0, JOINTS.index("pelvis")], frame.joints_2d[0, JOINTS.index("neck")]
    chest = pelvis + 0.75 * (neck - pelvis)
    torso = frame.image[int(round(chest[1])), int(round(chest[0]))].astype(float)
    assert torso @ skin_bgr / np.linalg.norm(torso) / np.linalg.norm(skin_bgr) < 0.95


def test_front_view_faces_the_camera_and_turned_views_turn(walk_frames):
    sl, sr = JOINTS.index("shoulder_l"), JOINTS.index("shoulder_r")
    front = walk_frames[0]
    assert front.view == "front" and front.azimuth_deg == 0.0
    # Facing the camera, the person's right is on the image's left.
    assert front.joints_2d[0, sr, 0] < front.joints_2d[0, sl, 0]
    left = next(render_clip("walk", view="left", size=SIZE, frames=1))
    right = next(render_clip("walk", view="right", size=SIZE, frames=1))
    assert (left.view, left.azimuth_deg, right.view, right.azimuth_deg) == ("left", 45.0, "right", -45.0)
    # Turned to its own left, the right shoulder comes towards the camera; and vice versa.
    assert left.joints_3d[0, sr, 2] < left.joints_3d[0, sl, 2] - 0.1
    assert right.joints_3d[0, sl, 2] < right.joints_3d[0, sr, 2] - 0.1


def test_still_camera_keeps_the_walk_in_frame():
    frames = list(render_clip("walk", size=SIZE, frames=60))
    for f in frames:
        np.testing.assert_array_equal(f.camera.translation, frames[0].camera.translation)
        np.testing.assert_array_equal(f.camera.rotation, frames[0].camera.rotation)
    points = np.concatenate([f.joints_2d[0] for f in frames])
    assert points[:, 0].min() > 0 and points[:, 0].max() < SIZE[0]
    assert points[:, 1].min() > 0 and points[:, 1].max() < SIZE[1]


def test_second_person_has_its_own_truth_and_place():
    frame = next(render_clip("walk", size=SIZE, frames=1, second_person="stand", distractor=True))
    assert frame.ids == (0, 1) and frame.actions == ("walk", "stand")
    assert frame.visible[1].sum() > 8
    pelvis = JOINTS.index("pelvis")
    assert frame.joints_2d[1, pelvis, 0] > frame.joints_2d[0, pelvis, 0]
    assert (frame.person_mask == 2).sum() > 50


def test_noise_and_texture_change_pixels_not_truth():
    plain = next(render_clip("stand", size=SIZE, frames=1))
    noisy = next(render_clip("stand", size=SIZE, frames=1, noise=8.0, texture=True, seed=3))
    np.testing.assert_array_equal(plain.joints_2d, noisy.joints_2d)
    difference = noisy.image.astype(float) - plain.image.astype(float)
    assert 4.0 < difference[plain.person_mask == 1].std() < 12.0


def test_render_command_writes_matching_video_and_exact_truth(tmp_path, capsys):
    out = tmp_path / "walk"
    command = DatasetCommand()
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(
        ["render", "--clip", "walk", "--view", "right", "--frames", "50", "--size", "160x120",
         "--out", str(out)]
    )
    assert command.run(args) == 0
    capture = cv2.VideoCapture(str(out / "video.mp4"))
    video_frames = 0
    while capture.read()[0]:
        video_frames += 1
    truth = read_truth(out / "truth.mcap")
    assert video_frames == 50
    assert {port: len(messages) for port, messages in truth.items()} == dict.fromkeys(truth, 50)
    for pose2d, pose3d, camera in zip(truth["pose2d"], truth["pose3d"], truth["camera"], strict=True):
        person2d, person3d = pose2d.people[0], pose3d.people[0]
        xyz = np.array([[j.x, j.y, j.z] for j in (person3d.joints[n] for n in JOINTS)])
        xy = np.array([[j.x, j.y] for j in (person2d.joints[n] for n in JOINTS)])
        assert np.abs(camera.project(xyz) - xy).max() < 0.5
    assert [m.frame for m in truth["pose2d"]] == list(range(50))
    assert truth["view"][0].view == "right" and truth["action"][0].people[0].label == "walk"

    sheet = parser.parse_args(["sheet", str(out), "--out", str(tmp_path / "sheet.png")])
    assert command.run(sheet) == 0
    image = cv2.imread(str(tmp_path / "sheet.png"))
    assert image.shape == (2 * SIZE[1], 4 * SIZE[0], 3)


def test_source_node_emits_every_port_each_frame():
    params = RenderedSource.Params(clip="run", frames=4, size=SIZE, view="30")
    node = RenderedSource(params, Context(node_id="video"))
    assert node.length() == 4
    frames = list(node.frames())
    assert len(frames) == 4
    times = [t for t, _ in frames]
    assert np.allclose(np.diff(times), 0.033332e9, atol=1)
    for index, (_, messages) in enumerate(frames):
        assert set(messages) == set(RenderedSource.outputs)
        assert messages["image"].image.shape == (SIZE[1], SIZE[0], 3)
        assert messages["pose2d"].people[0].joints.keys() == set(JOINTS)
        assert messages["pose3d"].frame_id == "camera"
        assert messages["view"].view == "left" and messages["view"].azimuth_deg == 30.0
        assert all(m.frame == index for m in messages.values())


def test_upper_framing_brings_the_arms_closer_and_keeps_them_in_the_picture():
    full = list(render_clip("punch", size=SIZE, frames=8))
    upper = list(render_clip("punch", size=SIZE, frames=8, framing="upper"))
    arms = [JOINTS.index(n) for n in ("shoulder_l", "elbow_l", "wrist_l", "shoulder_r", "elbow_r", "wrist_r")]

    def upper_arm(frames):
        return np.mean([np.linalg.norm(f.joints_2d[0, arms[0]] - f.joints_2d[0, arms[1]]) for f in frames])

    assert upper_arm(upper) > 1.4 * upper_arm(full)
    for frame in upper:
        points = frame.joints_2d[0, arms]
        assert np.all((points >= 0) & (points < SIZE)), "the arms must stay in an upper-body shot"
        # The truth is the same projection either way: each 3D joint lands on its 2D pixel.
        np.testing.assert_allclose(frame.camera.project(frame.joints_3d[0]), frame.joints_2d[0])


def test_render_command_takes_the_framing(tmp_path, capsys):
    command = DatasetCommand()
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(["render", "--clip", "punch", "--frames", "2", "--size", "96x72",
                              "--framing", "upper", "--out", str(tmp_path)])
    assert command.run(args) == 0
    assert (tmp_path / "video.mp4").is_file()
    assert parser.parse_args(["render", "--clip", "punch", "--out", str(tmp_path)]).framing == "full"
