"""`features.skin` on real video: tfjs-models' pose_1 (dark skin, rendered room) and asl_hand."""

import json
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from plugins.features.face import FaceTracker, FaceTrackParams
from plugins.features.skin import Skin
from plugins.messages import Frame
from plugins.messages.features import Faces, SkinBlob
from tests.conftest import SHARED_DATA
from workbench import Context

REAL = SHARED_DATA / "real" / "tfjs-models"


def require(name: str) -> Path:
    path = REAL / name
    if not path.is_file():
        pytest.skip(f"real clip absent: {path} (../shared/data is not mounted)")
    return path


def skin_blobs_of(video: Path, every: int, scale: float = 1.0) -> Iterator[tuple[int, list[SkinBlob]]]:
    """Every ``every``-th frame's skin blobs, the face tracker and the skin node run on all frames.

    Frames are resized by ``scale`` first.
    """
    capture = cv2.VideoCapture(str(video))
    tracker = FaceTracker(FaceTrackParams())
    skin = Skin(Skin.Params(), Context(node_id="skin"))
    t = 0
    while True:
        ok, image = capture.read()
        if not ok:
            capture.release()
            return
        if scale != 1.0:
            image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        face = tracker.step(image)
        out = skin.process(t, image=Frame(image=image), faces=Faces(faces=[face] if face else []))
        if t % every == 0:
            yield t, out["blobs"].blobs
        t += 1


def test_skin_blobs_include_the_hands_of_pose_1():
    keypoints = json.loads(require("pose_1.json").read_text())
    near_hand = total = blob_count = frames = 0
    for t, blobs in skin_blobs_of(require("pose_1.mp4"), every=4):
        points = keypoints[t]
        blob_points = np.array([(b.x, b.y) for b in blobs] + [e for b in blobs for e in b.ends]).reshape(-1, 2)
        # Within 0.6 of the forearm of the wrist: the hand lies beyond the wrist.
        for side in ("left", "right"):
            wrist = np.array([points[f"{side}_wrist"]["x"], points[f"{side}_wrist"]["y"]])
            elbow = np.array([points[f"{side}_elbow"]["x"], points[f"{side}_elbow"]["y"]])
            reach = 0.6 * np.linalg.norm(wrist - elbow)
            total += 1
            near_hand += len(blob_points) > 0 and np.linalg.norm(blob_points - wrist, axis=1).min() <= reach
        blob_count += len(blobs)
        frames += 1
    # Measured 100 % (60/60; 63 % with the luma-normalised CrCb model, which missed the hands
    # hanging in shade at Y ≈ 12 and the lit raised hands, 0.6× as saturated as the face).
    assert near_hand >= 0.9 * total
    # Not by flooding the frame: hands, neck, feet, stair edges and a window frame, ~8 blobs a frame.
    assert blob_count <= 10 * frames


def test_the_hand_of_asl_hand_is_a_skin_blob():
    # At half size (310×540), nearer the working resolution of the pipeline, and 4× faster.
    hands = 0.5 * np.array(json.loads(require("asl_hand.full.json").read_text()))[..., :2]
    hits = total = 0
    for t, blobs in skin_blobs_of(require("asl_hand.25fps.mp4"), every=5, scale=0.5):
        hand = hands[t]
        hand_width = np.ptp(hand[:, 0])
        total += 1
        for blob in blobs:
            bx, by, bw, bh = blob.box
            inside = (hand[:, 0] >= bx) & (hand[:, 0] <= bx + bw) & (hand[:, 1] >= by) & (hand[:, 1] <= by + bh)
            # One blob holds the hand (with its forearm) and has not spilled onto the background.
            if inside.mean() >= 0.9 and bw <= 2 * hand_width:
                hits += 1
                break
    # Measured 100 % (65/65; 2 % with the luma-normalised CrCb model: there is no face, the face
    # tracker's skin-head guesses are small patches of the forearm, and a model fitted to them
    # alone broke the fist into fragments).
    assert hits >= 0.9 * total
