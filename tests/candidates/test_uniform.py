"""`candidates.uniform`'s region of interest: the arms' reach for the wrists, each elbow's own."""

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


def test_each_elbow_has_the_grid_points_within_its_reach_of_its_own_shoulder():
    joints = uniform(step=8, elbow_reach_of_upper_arm=1.5)
    girdle = face_girdle(FACE, None)
    lattice = grid_points(region_of_interest(girdle, 2.6, (320, 240)), 8)
    for side in "lr":
        reach = np.hypot(*(lattice - girdle.shoulder(side)).T) <= 1.5 * girdle.upper_arm
        np.testing.assert_array_equal(joints[f"elbow_{side}"], lattice[reach])
        # Both wrists keep the whole box: a wrist reaches across the body.
        np.testing.assert_array_equal(joints[f"wrist_{side}"], lattice)
    assert 0 < len(joints["elbow_l"]) < len(lattice) / 2
    assert not np.array_equal(joints["elbow_l"], joints["elbow_r"])


def test_a_longer_elbow_reach_only_adds_points():
    near, far = uniform(elbow_reach_of_upper_arm=1.0), uniform(elbow_reach_of_upper_arm=2.0)
    for side in "lr":
        assert len(far[f"elbow_{side}"]) > len(near[f"elbow_{side}"])
        assert {tuple(p) for p in near[f"elbow_{side}"]} <= {tuple(p) for p in far[f"elbow_{side}"]}


def test_the_whole_frame_is_every_joints_region():
    joints = uniform(roi="frame", step=8)
    for name in ("elbow_l", "elbow_r", "wrist_l", "wrist_r"):
        assert len(joints[name]) == 40 * 30
