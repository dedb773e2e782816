"""ASF/AMC loading on a small skeleton with forward kinematics computed independently (scipy)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from plugins.messages import JOINTS
from plugins.mocap import load_asf_amc, load_clip

BONES = [
    # name, direction, length, axis, dof
    ("lhipjoint", "1 0 0", 2, "0 0 0", ""),
    ("lfemur", "0 -1 0", 10, "0 0 20", "rx ry rz"),
    ("ltibia", "0 -1 0", 10, "0 0 0", "rx"),
    ("lfoot", "0 0 1", 3, "0 0 0", ""),
    ("rhipjoint", "-1 0 0", 2, "0 0 0", ""),
    ("rfemur", "0 -1 0", 10, "0 0 -20", "rx ry rz"),
    ("rtibia", "0 -1 0", 10, "0 0 0", "rx"),
    ("rfoot", "0 0 1", 3, "0 0 0", ""),
    ("thorax", "0 1 0", 10, "0 0 0", "rx ry rz"),
    ("lowerneck", "0 1 0", 2, "0 0 0", ""),
    ("head", "0 1 0", 4, "0 0 0", ""),
    ("lclavicle", "1 0 0", 3, "0 0 0", ""),
    ("lhumerus", "1 0 0", 6, "0 0 0", "rx ry rz"),
    ("lradius", "1 0 0", 5, "0 0 0", "rx"),
    ("rclavicle", "-1 0 0", 3, "0 0 0", ""),
    ("rhumerus", "-1 0 0", 6, "0 0 0", "rx ry rz"),
    ("rradius", "-1 0 0", 5, "0 0 0", "rx"),
]
HIERARCHY = """root lhipjoint rhipjoint thorax
lhipjoint lfemur
lfemur ltibia
ltibia lfoot
rhipjoint rfemur
rfemur rtibia
rtibia rfoot
thorax lowerneck lclavicle rclavicle
lowerneck head
lclavicle lhumerus
lhumerus lradius
rclavicle rhumerus
rhumerus rradius"""
SCALE = 0.0254 / 0.45


def _asf() -> str:
    text = ":version 1.10\n:name test\n:units\n  mass 1.0\n  length 0.45\n  angle deg\n"
    text += ":root\n  order TX TY TZ RX RY RZ\n  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n"
    text += ":bonedata\n"
    for i, (name, direction, length, axis, dof) in enumerate(BONES, start=1):
        text += f"  begin\n    id {i}\n    name {name}\n    direction {direction}\n"
        text += f"    length {length}\n    axis {axis} XYZ\n"
        if dof:
            text += f"    dof {dof}\n    limits" + " (-180 180)\n" * len(dof.split())
        text += "  end\n"
    return text + ":hierarchy\n  begin\n" + HIERARCHY + "\n  end\n"


def _amc() -> str:
    rest = "\n".join(
        f"{name} " + " ".join("0" for _ in dof.split()) for name, _, _, _, dof in BONES if dof
    )
    moved = rest.replace("lfemur 0 0 0", "lfemur 90 0 0").replace("ltibia 0", "ltibia -45")
    return (
        ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 20 0 0 0 0\n" + rest
        + "\n2\nroot 5 20 1 0 90 0\n" + moved + "\n"
    )


@pytest.fixture
def files(tmp_path):
    (tmp_path / "07.asf").write_text(_asf())
    (tmp_path / "07_01.amc").write_text(_amc())
    return tmp_path / "07.asf", tmp_path / "07_01.amc"


def test_rest_frame_is_the_bone_directions(files):
    motion = load_asf_amc(*files, action="walk")
    joints = motion.joint_positions()[0] / SCALE
    at = {name: joints[k] for k, name in enumerate(JOINTS)}
    np.testing.assert_allclose(at["pelvis"], [0, 20, 0], atol=1e-9)
    np.testing.assert_allclose(at["hip_l"], [2, 20, 0], atol=1e-9)
    np.testing.assert_allclose(at["knee_l"], [2, 10, 0], atol=1e-9)
    np.testing.assert_allclose(at["ankle_r"], [-2, 0, 0], atol=1e-9)
    np.testing.assert_allclose(at["neck"], [0, 30, 0], atol=1e-9)
    np.testing.assert_allclose(at["head"], [0, 34, 0], atol=1e-9)
    np.testing.assert_allclose(at["shoulder_l"], [3, 30, 0], atol=1e-9)
    np.testing.assert_allclose(at["elbow_r"], [-9, 30, 0], atol=1e-9)
    np.testing.assert_allclose(at["wrist_l"], [14, 30, 0], atol=1e-9)


def test_moved_frame_matches_acclaim_kinematics(files):
    motion = load_asf_amc(*files, action="walk", fps=60)
    assert motion.frame_time == pytest.approx(1 / 60)
    joints = motion.joint_positions()[1] / SCALE
    at = {name: joints[k] for k, name in enumerate(JOINTS)}

    def fixed(angles, order="xyz"):  # rotations about fixed axes, applied in order
        return Rotation.from_euler(order, angles, degrees=True).as_matrix()

    root = fixed([0, 90, 0])
    c_femur = fixed([0, 0, 20])
    w_femur = root @ c_femur @ fixed([90, 0, 0]) @ c_femur.T
    w_tibia = w_femur @ fixed([-45], "x")
    hip = np.array([5, 20, 1]) + root @ np.array([2, 0, 0])
    knee = hip + w_femur @ np.array([0, -10, 0])
    ankle = knee + w_tibia @ np.array([0, -10, 0])
    np.testing.assert_allclose(at["hip_l"], hip, atol=1e-9)
    np.testing.assert_allclose(at["knee_l"], knee, atol=1e-9)
    np.testing.assert_allclose(at["ankle_l"], ankle, atol=1e-9)
    np.testing.assert_allclose(at["wrist_r"], [5, 30, 1] + root @ np.array([-14, 0, 0]), atol=1e-9)


def test_load_clip_finds_the_subject_skeleton(files):
    motion = load_clip(files[1], action="run")
    assert motion.action == "run" and len(motion) == 2
    assert load_clip(files[1]).action == "unknown"
