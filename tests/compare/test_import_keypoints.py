"""``workbench import keypoints``: other tools' COCO-17 keypoints as Pose2D recordings."""

from __future__ import annotations

import json

import cv2
import pytest

from plugins.messages import Pose2D
from plugins.metrics import Pose2DAccuracy
from plugins.metrics.keypoints import COCO17, keypoints_to_poses
from tests.compare.recorded import write_recording
from tests.conftest import SHARED_DATA
from workbench import InputError
from workbench.cli import main
from workbench.compare import compare
from workbench.recording import Recording
from workbench.report import write_report

POSE_1 = SHARED_DATA / "real" / "tfjs-models"


def coco_triples(shift: float = 0.0, v: int = 2) -> list[float]:
    """A flat COCO keypoint list: keypoint k at (10 k + shift, 100 + k), visibility v."""
    return [value for k in range(17) for value in (10.0 * k + shift, 100.0 + k, v)]


def test_coco_mapping_derives_neck_pelvis_and_head():
    pose = keypoints_to_poses([coco_triples()])[0]
    joints = pose.people[0].joints

    # COCO order: 0 nose, 3/4 ears, 5/6 shoulders, 11/12 hips, 9 left wrist.
    assert (joints["head"].x, joints["head"].y) == (0.0, 100.0)
    assert (joints["neck"].x, joints["neck"].y) == (55.0, 105.5)
    assert (joints["pelvis"].x, joints["pelvis"].y) == (115.0, 111.5)
    assert (joints["wrist_l"].x, joints["wrist_l"].y) == (90.0, 109.0)
    assert set(joints) == {
        "head", "neck", "pelvis", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l",
        "wrist_r", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r",
    }


def test_coco_visibility_flags_drop_unlabelled_and_mark_occluded():
    triples = coco_triples()
    triples[0 * 3 + 2] = 0  # nose not labelled: the head falls back to mid-ears
    triples[5 * 3 + 2] = 1  # left shoulder occluded
    joints = keypoints_to_poses([triples])[0].people[0].joints

    assert joints["head"].x == pytest.approx((30.0 + 40.0) / 2)
    assert not joints["shoulder_l"].visible and not joints["neck"].visible
    assert joints["shoulder_r"].visible


def test_named_keypoints_with_scores_and_several_people():
    person = [{"name": name, "x": 0.5, "y": 0.25, "score": 0.8} for name in COCO17]
    poses = keypoints_to_poses([[person, person]], size=(640, 480))

    assert len(poses[0].people) == 2
    wrist = poses[0].people[1].joints["wrist_r"]
    assert (wrist.x, wrist.y, wrist.confidence) == (320.0, 120.0, 0.8)


def test_the_command_writes_a_recording(tmp_path):
    source = tmp_path / "kp.json"
    source.write_text(json.dumps([coco_triples(), coco_triples(shift=1.0)]))
    out = tmp_path / "kp.mcap"

    assert main(["import", "keypoints", str(source), "--format", "coco17", "--out", str(out)]) == 0

    recording = Recording(out, {Pose2D.type_name: Pose2D})
    assert recording.topics() == {"/truth/pose2d": Pose2D.type_name}
    frames = [(t, m.frame, m.people[0].joints["head"].x) for _, t, m in recording.messages()]
    assert frames == [(0, 0, 0.0), (33_333_333, 1, 1.0)]


def test_normalised_without_a_size_is_a_usage_error(tmp_path, capsys):
    source = tmp_path / "kp.json"
    source.write_text(json.dumps([coco_triples()]))

    code = main(["import", "keypoints", str(source), "--normalised", "--out", str(tmp_path / "x.mcap")])

    assert code == 2
    assert "--size" in capsys.readouterr().err


def test_not_keypoints_is_an_input_error():
    with pytest.raises(InputError, match="frame 0"):
        keypoints_to_poses([{"nose": [1, 2]}, 3])


@pytest.mark.skipif(not (POSE_1 / "pose_1.json").is_file(), reason="../shared/data/real/tfjs-models is absent")
def test_a_run_scored_against_movenet_on_a_real_clip(tmp_path):
    source = POSE_1 / "pose_1.json"
    truth = tmp_path / "movenet.mcap"
    assert main(["import", "keypoints", str(source), "--format", "coco17", "--out", str(truth)]) == 0
    # A "run" that is MoveNet with its left wrist one upper arm off in every 4th frame.
    poses = keypoints_to_poses(json.loads(source.read_text()))
    for pose in poses[::4]:
        joints = pose.people[0].joints
        arm = abs(joints["elbow_l"].y - joints["shoulder_l"].y) + abs(joints["elbow_l"].x - joints["shoulder_l"].x)
        joints["wrist_l"].x += arm
    run = write_recording(tmp_path / "run.mcap", {"/movenet/pose2d": poses}, {"input.video": str(POSE_1 / "pose_1.mp4")})

    comparison = compare([run], truth, metrics=[Pose2DAccuracy()])
    summary = comparison.runs[0].scores[0].summary
    index = write_report(comparison, tmp_path / "report")

    assert len(poses) == 120
    assert summary["frame_error_rate"] == pytest.approx(30 / 120)
    assert summary["pck.wrist_l"] == pytest.approx(90 / 120)
    assert summary["pck.elbow_r"] == 1.0
    # The frames where the run goes wrong come from the clip itself, with both poses drawn.
    overlays = sorted(index.parent.glob("overlay-*.png"))
    assert overlays and cv2.imread(str(overlays[0])).std() > 20
