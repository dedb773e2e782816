"""Silhouette hints: W4 extremities on drawn figures, synthetic video with shake, the real clip."""

from __future__ import annotations

from collections import Counter, defaultdict
from pathlib import Path

import cv2
import numpy as np
import pytest

from plugins.hints.silhouette import (
    HAND_LENGTH,
    SHOULDER_HEIGHT,
    SOLE_TO_ANKLE,
    SilhouetteHints,
    blob_quality,
    boundary_extremities,
    estimate_camera_motion,
    person_blobs,
    silhouette_parts,
)
from plugins.hints.track import TrackHints
from plugins.messages import Frame, Joint2D, Person2D, Pose2D
from workbench import Context

REAL_CLIP = (
    Path(__file__).resolve().parents[2]
    / ".."
    / "shared"
    / "data"
    / "real"
    / "openpose"
    / "video.avi"
)


def draw_figure(image: np.ndarray, x: int, y: int, value) -> dict[str, tuple[int, int]]:
    """A star-shaped person with arms out and legs apart, head top at (x, y); returns where its
    extremities are."""
    cv2.circle(image, (x, y + 12), 12, value, -1)
    cv2.rectangle(image, (x - 5, y + 20), (x + 5, y + 30), value, -1)
    cv2.rectangle(image, (x - 15, y + 27), (x + 15, y + 102), value, -1)
    cv2.line(image, (x - 12, y + 37), (x - 50, y + 72), value, 7)
    cv2.line(image, (x + 12, y + 37), (x + 50, y + 72), value, 7)
    cv2.line(image, (x - 8, y + 100), (x - 25, y + 170), value, 9)
    cv2.line(image, (x + 8, y + 100), (x + 25, y + 170), value, 9)
    return {
        "head": (x, y),
        "hand_r": (x - 50, y + 72),
        "hand_l": (x + 50, y + 72),
        "foot_r": (x - 25, y + 170),
        "foot_l": (x + 25, y + 170),
    }


def test_boundary_extremities_of_a_plus_sign_are_its_four_tips():
    mask = np.zeros((101, 101), np.uint8)
    mask[45:56, 5:96] = 1
    mask[5:96, 45:56] = 1
    (blob,) = person_blobs(mask, min_area=10, min_aspect=0.5)
    tips = blob.contour[boundary_extremities(blob.contour, blob.centroid)]
    assert len(tips) == 4
    assert sorted(np.round(np.abs(tips - 50).max(axis=1)).tolist()) == [45] * 4


def test_silhouette_parts_land_on_the_drawn_figure():
    mask = np.zeros((240, 320), np.uint8)
    truth = draw_figure(mask, 160, 30, 1)
    (blob,) = person_blobs(mask, min_area=500)
    found = defaultdict(list)
    for name, x, y, reliability in silhouette_parts(blob):
        found[name].append((x, y, reliability))
    assert Counter({name: len(v) for name, v in found.items()}) == Counter(
        head=1, torso=1, hand_l=1, hand_r=1, foot_l=1, foot_r=1
    )
    # The hints name the head's centre, the ankles and the wrists, not the outline's tips: the
    # head point is the drawn head circle's centre, the feet sit an ankle's height above the soles
    # and the hands a hand's length in from the fingertips, toward the shoulders.
    h = 170 + 1
    shoulder = np.array([160.0, 30 + (1 - SHOULDER_HEIGHT) * h])
    anatomy = {"head": np.array([160.0, 30 + 12])}
    for name, (x, y) in truth.items():
        if name.startswith("foot"):
            anatomy[name] = np.array([x, y - SOLE_TO_ANKLE * h])
        elif name.startswith("hand"):
            tip = np.array([x, y], dtype=float)
            anatomy[name] = tip + HAND_LENGTH * h * (shoulder - tip) / np.linalg.norm(shoulder - tip)
    for name, (x, y) in anatomy.items():
        fx, fy, reliability = found[name][0]
        assert np.hypot(fx - x, fy - y) <= 8, name
        assert 0.0 < reliability <= found["torso"][0][2]  # scaled by the blob's quality
    torso_x, torso_y, _ = found["torso"][0]
    assert abs(torso_x - 160) < 2 and 80 < torso_y < 130


def test_blob_quality_prefers_an_upright_solid_silhouette():
    star = np.zeros((240, 320), np.uint8)
    draw_figure(star, 160, 30, 1)
    upright = np.zeros((240, 320), np.uint8)
    cv2.ellipse(upright, (160, 120), (30, 85), 0, 0, 360, 1, -1)
    (star_blob,) = person_blobs(star, min_area=500)
    (upright_blob,) = person_blobs(upright, min_area=500)
    assert blob_quality(upright_blob) > 0.9 > 0.5 > blob_quality(star_blob) > 0.0


def test_blob_filters_drop_specks_and_lying_shapes():
    mask = np.zeros((200, 300), np.uint8)
    draw_figure(mask, 60, 10, 1)
    mask[150:170, 150:280] = 1  # wide: not a standing person
    mask[20:24, 250:253] = 1  # speck
    blobs = person_blobs(mask, min_area=200)
    assert len(blobs) == 1 and blobs[0].box[0] < 60


def test_a_body_cut_across_joins_whole_and_neighbours_stay_apart():
    mask = np.zeros((240, 400), np.uint8)
    truth = draw_figure(mask, 80, 20, 1)
    mask[20 + 70 : 20 + 84, :200] = 0  # cut across the waist: chest and legs come apart
    cv2.ellipse(mask, (170, 120), (16, 55), 0, 0, 360, 1, -1)  # a neighbour at the same height
    cv2.ellipse(mask, (320, 60), (12, 35), 0, 0, 360, 1, -1)  # a person stacked on another,
    cv2.ellipse(mask, (320, 202), (12, 35), 0, 0, 360, 1, -1)  # far below (gap 0.35 H)
    assert len(person_blobs(mask, min_area=400)) == 4  # the legs alone; the chest is too squat
    blobs = person_blobs(mask, min_area=400, max_gap=0.3)
    assert [blob.box[0] < 40 for blob in blobs] == [True, False, False, False]
    whole = blobs[0]
    assert whole.box[1] == 20 and whole.box[1] + whole.box[3] > 185
    parts = {name: (x, y) for name, x, y, _ in silhouette_parts(whole)}
    assert abs(parts["head"][1] - truth["head"][1]) < 0.1 * whole.box[3]
    assert abs(parts["foot_l"][1] - truth["foot_l"][1]) < 0.1 * whole.box[3]


def test_feet_are_at_the_bottom_not_a_bag_beside_the_legs():
    mask = np.zeros((240, 320), np.uint8)
    truth = draw_figure(mask, 160, 30, 1)
    cv2.line(mask, (172, 100), (200, 160), 1, 9)  # a bag swinging from the hip, ending at 0.75 H
    (blob,) = person_blobs(mask, min_area=500)
    feet = [(x, y) for name, x, y, _ in silhouette_parts(blob) if name.startswith("foot_")]
    assert len(feet) == 2
    assert all(y > truth["foot_l"][1] - 0.1 * blob.box[3] for _, y in feet)


def textured_background(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    noise = rng.integers(0, 255, (height // 8, width // 8, 3), dtype=np.uint8)
    return cv2.GaussianBlur(
        cv2.resize(noise, (width, height), interpolation=cv2.INTER_CUBIC), (5, 5), 0
    )


def test_camera_motion_is_recovered_from_a_shifted_frame():
    rng = np.random.default_rng(0)
    scene = cv2.cvtColor(textured_background(rng, 300, 400), cv2.COLOR_BGR2GRAY)
    previous, current = scene[20:260, 20:340], scene[23:263, 15:335]  # camera moved by (-5, +3)
    homography = estimate_camera_motion(previous, current)
    np.testing.assert_allclose(homography[:2, 2], [-5, 3], atol=0.3)
    np.testing.assert_allclose(homography[:2, :2], np.eye(2), atol=0.01)


@pytest.mark.parametrize(("shake", "stabilised"), [(0, False), (4, False), (4, True)])
def test_a_walking_figure_is_tracked_with_parts_on_it(shake, stabilised):
    rng = np.random.default_rng(1)
    scene = textured_background(rng, 300, 420)
    hints = SilhouetteHints(
        SilhouetteHints.Params(warmup=5, stabilised=stabilised), Context(node_id="sil")
    )
    tracker = TrackHints(TrackHints.Params(min_hits=2), Context(node_id="track"))
    errors, ids = [], set()
    first = None
    for t in range(40):
        dx, dy = rng.integers(-shake, shake + 1, 2) if shake else (0, 0)
        first = (dx, dy) if first is None else first
        frame = scene[30 + dy : 270 + dy, 50 + dx : 370 + dx].copy()
        if t >= 8:  # the person walks in after the background has been seen
            truth = draw_figure(frame, 60 + 4 * t, 30, (40, 40, 200))
        out = tracker.process(t, hints=hints.process(t, image=Frame(image=frame))["hints"])["hints"]
        if t >= 14:
            assert len(out.people) == 1
            ids.add(out.people[0].id)
            parts = {part.name: part for part in out.people[0].parts}
            # Stabilised hints are in the first frame's pixels, where the shake is undone.
            ox, oy = (dx - first[0], dy - first[1]) if stabilised else (0, 0)
            for name, drop in (("head", 12), ("foot_l", -SOLE_TO_ANKLE * 171), ("foot_r", -SOLE_TO_ANKLE * 171)):
                x, y = truth[name][0] + ox, truth[name][1] + oy + drop
                errors.append(np.hypot(parts[name].x - x, parts[name].y - y))
    assert ids == {0}
    assert np.median(errors) < 6


def test_arm_joints_from_an_upper_body_pose_join_the_blob_they_fall_in():
    hints = SilhouetteHints(SilhouetteHints.Params(warmup=5), Context(node_id="sil"))
    background = np.full((240, 320, 3), 90, np.uint8)
    for t in range(5):
        hints.process(t, image=Frame(image=background))
    image = background.copy()
    draw_figure(image, 160, 30, (200, 200, 200))
    arms = Pose2D(
        people=[
            Person2D(
                id=0,
                joints={
                    "elbow_l": Joint2D(x=190, y=85, confidence=0.7),
                    "wrist_l": Joint2D(x=210, y=102, confidence=0.9),
                },
            ),
            Person2D(id=1, joints={"elbow_r": Joint2D(x=20, y=20)}),  # nobody there
        ]
    )
    (person,) = hints.process(5, image=Frame(image=image), arms=arms)["hints"].people
    merged = [
        (p.name, p.x, p.y, p.reliability) for p in person.parts if p.name in ("elbow_l", "elbow_r")
    ]
    assert merged == [("elbow_l", 190, 85, 0.7)]
    assert ("hand_l", 210, 102, 0.9) in [(p.name, p.x, p.y, p.reliability) for p in person.parts]


def test_real_clip_gives_persistent_tracks_with_head_and_feet():
    if not REAL_CLIP.exists():
        pytest.skip(f"real clip not found at {REAL_CLIP}")
    capture = cv2.VideoCapture(str(REAL_CLIP))
    hints = SilhouetteHints(SilhouetteHints.Params(), Context(node_id="sil"))
    tracker = TrackHints(TrackHints.Params(), Context(node_id="track"))
    frames_with = defaultdict(Counter)
    for t in range(100):
        ok, image = capture.read()
        assert ok
        image = cv2.resize(image, (640, 360), interpolation=cv2.INTER_AREA)
        out = tracker.process(t, hints=hints.process(t, image=Frame(image=image))["hints"])["hints"]
        for person in out.people:
            names = {part.name for part in person.parts}
            x, y, w, h = person.box
            heads = [p for p in person.parts if p.name == "head"]
            assert all(y - 1 <= p.y <= y + 0.35 * h for p in heads)
            frames_with[person.id].update(["frames"] + sorted(names))
    capture.release()
    persistent = {i: c for i, c in frames_with.items() if c["frames"] >= 30}
    assert len(persistent) >= 3
    for counts in persistent.values():
        assert counts["head"] == counts["frames"]
        assert counts["foot_l"] + counts["foot_r"] >= counts["frames"]
