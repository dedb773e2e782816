import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from plugins.features.face import FaceTracker, FaceTrackParams, match_template, skin_head_detections
from plugins.features.motion import grey_image
from tests.conftest import SHARED_DATA

REAL = SHARED_DATA / "real" / "tfjs-models"


def skin_head_track(box: tuple[float, float, float, float], velocity: tuple[float, float]) -> FaceTracker:
    """A tracker following a skin-coloured head at ``box``, moving ``velocity`` px per frame."""
    tracker = FaceTracker(FaceTrackParams())
    tracker.box, tracker.velocity, tracker.source = box, np.array(velocity, dtype=float), "skin_head"
    tracker.template = np.full((10, 10), 128, np.uint8)
    tracker.frames_seen = 1  # no scheduled cascade search this frame
    return tracker


def test_a_track_coasting_out_of_the_frame_ends_without_an_error():
    tracker = skin_head_track((300.0, 100.0, 10.0, 10.0), (200.0, 0.0))
    blank = np.zeros((240, 320, 3), np.uint8)
    for _ in range(tracker.params.max_missed + 2):
        assert tracker.step(blank) is None or tracker.box is not None
    assert tracker.box is None


def test_a_new_track_starts_at_rest():
    tracker = skin_head_track((150.0, 100.0, 10.0, 10.0), (-60.0, 0.0))
    blank = np.zeros((240, 320, 3), np.uint8)
    while tracker.box is not None:
        tracker.step(blank)
    np.testing.assert_array_equal(tracker.velocity, [0.0, 0.0])


def test_template_match_recovers_a_shifted_patch():
    rng = np.random.default_rng(0)
    grey = (rng.random((80, 80)) * 255).astype(np.uint8)
    template = grey[30:46, 40:56].copy()
    box, score = match_template(grey, template, centre=(44.0, 41.0), radius=8)
    assert box[:2] == (40.0, 30.0) and score > 0.99


def test_grey_of_a_window_is_the_window_of_the_grey_image():
    # The tracker makes grey only the template's window, not the whole frame.
    image = np.random.default_rng(2).integers(0, 256, (60, 90, 3), dtype=np.uint8)
    assert np.array_equal(grey_image(image[7:41, 13:70]), grey_image(image)[7:41, 13:70])
    grey = grey_image(image)
    assert grey.shape == (60, 90) and grey_image(grey) is grey


def test_skin_head_is_the_round_blob_not_the_arm():
    image = np.full((120, 160, 3), 140, np.uint8)
    cv2.circle(image, (80, 30), 9, (128, 163, 222), -1)
    cv2.line(image, (20, 90), (70, 100), (128, 163, 222), 6)
    (head, *others) = skin_head_detections(image)
    x, y, w, h = head.box
    assert abs(x + w / 2 - 80) <= 1 and abs(y + h / 2 - 30) <= 1 and not others


def read_video(path: Path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            return frames
        frames.append(image)


@pytest.fixture(scope="module")
def pose_1():
    if not (REAL / "pose_1.mp4").is_file():
        pytest.skip(f"real clip absent: {REAL / 'pose_1.mp4'} (../shared/data is not mounted)")
    return read_video(REAL / "pose_1.mp4"), json.loads((REAL / "pose_1.json").read_text())


def test_face_found_in_nearly_every_frame_of_pose_1(pose_1):
    frames, keypoints = pose_1
    tracker = FaceTracker(FaceTrackParams())
    hits = 0
    for image, points in zip(frames, keypoints, strict=True):
        face = tracker.step(image)
        nose = points["nose"]
        hits += face is not None and face.x <= nose["x"] <= face.x + face.w and face.y <= nose["y"] <= face.y + face.h
    assert hits >= 0.95 * len(frames)
