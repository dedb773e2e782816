"""`candidates.uniform`'s region of interest: each elbow's and wrist's reach of its own shoulder."""

import numpy as np

from plugins.candidates.girdle import face_girdle
from plugins.candidates.uniform import UniformCandidates, grid_points, region_of_interest
from plugins.messages import Frame
from plugins.messages.features import Face, Faces
from workbench import Context

FACE = Face(x=150, y=40, w=20, h=20)


def uniform(**params) -> dict[str, np.ndarray]:
    node = UniformCandidates(UniformCandidates.Params(**params), Context(node_id="u"))
    out = node.process(0, image=Frame(image=np.zeros((240, 320, 3), np.uint8)), faces=Faces(faces=[FACE]))
    return {name: joint.points for name, joint in out["candidates"].joints.items()}


def test_each_arm_joint_has_the_grid_points_within_its_reach_of_its_own_shoulder():
    joints = uniform(step=8, elbow_reach_of_upper_arm=1.5, reach_of_upper_arm=2.5)
    girdle = face_girdle(FACE, None)
    lattice = grid_points(region_of_interest(girdle, 2.5, (320, 240)), 8)
    for side in "lr":
        distance = np.hypot(*(lattice - girdle.shoulder(side)).T) / girdle.upper_arm
        np.testing.assert_array_equal(joints[f"elbow_{side}"], lattice[distance <= 1.5])
        np.testing.assert_array_equal(joints[f"wrist_{side}"], lattice[distance <= 2.5])
    for joint in ("elbow", "wrist"):
        assert 0 < len(joints[f"{joint}_l"]) < len(lattice)
        assert not np.array_equal(joints[f"{joint}_l"], joints[f"{joint}_r"])
    # The grid's box is the one that holds both wrists' discs: it reaches the farthest wrist.
    for axis in (0, 1):
        wrists = np.concatenate([joints["wrist_l"], joints["wrist_r"]])[:, axis]
        assert wrists.min() - lattice[:, axis].min() < 8 and lattice[:, axis].max() - wrists.max() < 8


def test_a_longer_reach_only_adds_points():
    for joint, param in (("elbow", "elbow_reach_of_upper_arm"), ("wrist", "reach_of_upper_arm")):
        near, far = uniform(**{param: 1.0}), uniform(**{param: 2.0})
        for side in "lr":
            assert len(far[f"{joint}_{side}"]) > len(near[f"{joint}_{side}"])
            assert {tuple(p) for p in near[f"{joint}_{side}"]} <= {tuple(p) for p in far[f"{joint}_{side}"]}


def test_the_whole_frame_is_every_joints_region():
    joints = uniform(roi="frame", step=8)
    for name in ("elbow_l", "elbow_r", "wrist_l", "wrist_r"):
        assert len(joints[name]) == 40 * 30
