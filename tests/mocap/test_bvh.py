"""BVH loading on a small file with hand-computed forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from plugins.messages import JOINTS
from plugins.mocap import load_bvh, load_clip

CHANNELS = "CHANNELS 3 Zrotation Xrotation Yrotation"


def _chain(name: str, offsets: list[tuple[str, str]], end: str) -> str:
    text = ""
    for joint, offset in offsets:
        text += f"JOINT {joint}\n{{\nOFFSET {offset}\n{CHANNELS}\n"
    text += f"End Site\n{{\nOFFSET {end}\n}}\n" + "}\n" * len(offsets)
    return text


BVH = (
    "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\n"
    "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    + _chain("l", [("LeftUpLeg", "10 0 0"), ("LeftLeg", "0 -40 0"), ("LeftFoot", "0 -40 0")], "0 0 10")
    + _chain("r", [("RightUpLeg", "-10 0 0"), ("RightLeg", "0 -40 0"), ("RightFoot", "0 -40 0")], "0 0 10")
    + f"JOINT Spine\n{{\nOFFSET 0 20 0\n{CHANNELS}\n"
    + _chain("n", [("Neck", "0 30 0"), ("Head", "0 10 0")], "0 20 0")
    + _chain("la", [("LeftArm", "20 25 0"), ("LeftForeArm", "30 0 0"), ("LeftHand", "25 0 0")], "5 0 0")
    + _chain("ra", [("RightArm", "-20 25 0"), ("RightForeArm", "-30 0 0"), ("RightHand", "-25 0 0")], "-5 0 0")
    + "}\n}\n"
)
# Channel columns: Hips 6, then 3 per joint in file order.
ORDER = ["LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot", "Spine",
         "Neck", "Head", "LeftArm", "LeftForeArm", "LeftHand", "RightArm", "RightForeArm", "RightHand"]


def _frame(root: tuple[float, ...], **joints: tuple[float, float, float]) -> str:
    values = list(root)
    for joint in ORDER:
        values += list(joints.get(joint, (0.0, 0.0, 0.0)))
    return " ".join(str(v) for v in values)


@pytest.fixture
def bvh_file(tmp_path):
    path = tmp_path / "walk_test.bvh"
    frames = [
        # Rest, but the left hip turned Rz(90)·Rx(90): the knee offset (0,-40,0) goes to (0,0,-40).
        _frame((0, 100, 0, 0, 0, 0), LeftUpLeg=(90, 90, 0)),
        # Root moved and yawed 90° about y; left arm raised by Rz(90).
        _frame((50, 100, 0, 0, 0, 90), LeftArm=(90, 0, 0)),
    ]
    path.write_text(BVH + "MOTION\nFrames: 2\nFrame Time: 0.04\n" + "\n".join(frames) + "\n")
    return path


def test_bvh_forward_kinematics_known_answers(bvh_file):
    motion = load_bvh(bvh_file, action="walk")
    assert len(motion) == 2 and motion.frame_time == pytest.approx(0.04)
    joints = motion.joint_positions()
    at = {name: joints[:, k] for k, name in enumerate(JOINTS)}
    np.testing.assert_allclose(at["pelvis"][0], [0.0, 1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(at["hip_l"][0], [0.1, 1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(at["knee_l"][0], [0.1, 1.0, -0.4], atol=1e-9)
    np.testing.assert_allclose(at["ankle_l"][0], [0.1, 1.0, -0.8], atol=1e-9)
    np.testing.assert_allclose(at["knee_r"][0], [-0.1, 0.6, 0.0], atol=1e-9)
    np.testing.assert_allclose(at["shoulder_l"][0], [0.2, 1.45, 0.0], atol=1e-9)
    np.testing.assert_allclose(at["wrist_r"][0], [-0.75, 1.45, 0.0], atol=1e-9)
    # The head is the midpoint of the Head joint and its end site.
    np.testing.assert_allclose(at["head"][0], [0.0, 1.7, 0.0], atol=1e-9)
    # Frame 1: yaw 90° maps x to −z.
    np.testing.assert_allclose(at["hip_l"][1], [0.5, 1.0, -0.1], atol=1e-9)
    np.testing.assert_allclose(at["elbow_l"][1], [0.5, 1.75, -0.2], atol=1e-9)
    np.testing.assert_allclose(at["wrist_l"][1], [0.5, 2.0, -0.2], atol=1e-9)


def test_load_clip_reads_bvh_by_path_with_action_from_name(bvh_file):
    motion = load_clip(bvh_file)
    assert motion.action == "walk" and motion.name == "walk_test"
    assert motion.resample(50).frame_time == pytest.approx(0.02)


def test_bvh_errors_name_the_problem(tmp_path):
    broken = tmp_path / "bad.bvh"
    broken.write_text("HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n}\n"
                      "MOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n")
    with pytest.raises(ValueError, match="no joint for"):
        load_bvh(broken, action="x")
    short = tmp_path / "short.bvh"
    short.write_text(BVH + "MOTION\nFrames: 2\nFrame Time: 0.04\n1 2 3\n")
    with pytest.raises(ValueError, match="motion values"):
        load_bvh(short, action="x")
