import numpy as np

from plugins.candidates.uniform import UniformCandidates
from plugins.features.overlay import (
    DOT_DIAMETER,
    JOINT_COLOURS,
    draw_annotations,
    feature_annotations,
)
from plugins.messages import Candidates, Frame, JointCandidates
from plugins.messages.features import Face, Faces
from workbench import Context
from workbench.foxglove import Color, PointsAnnotationType


def test_candidates_are_one_points_annotation_per_joint_in_its_colour():
    elbows = JointCandidates(points=np.array([[10, 20], [30, 40]], np.float32), scores=np.ones(2, np.float32))
    none = JointCandidates(points=np.zeros((0, 2), np.float32), scores=np.zeros(0, np.float32))
    candidates = Candidates(strategy="detected", joints={"elbow_l": elbows, "wrist_l": none})
    annotations = feature_annotations(5, candidates=candidates)
    (dots,) = annotations.points
    assert dots.type == PointsAnnotationType.POINTS and dots.thickness == DOT_DIAMETER
    assert [(p.x, p.y) for p in dots.points] == [(10, 20), (30, 40)]
    assert dots.outline_color == Color.hex(JOINT_COLOURS["elbow_l"]) and not annotations.circles


def test_uniform_grid_drawn_for_every_joint_and_painted():
    node = UniformCandidates(UniformCandidates.Params(roi="frame", step=8), Context(node_id="u"))
    image = np.zeros((240, 320, 3), np.uint8)
    faces = Faces(faces=[Face(x=150, y=40, w=20, h=20)])
    candidates = node.process(0, image=Frame(image=image), faces=faces)["candidates"]
    annotations = feature_annotations(0, faces=faces, candidates=candidates)
    dots = [a for a in annotations.points if a.type == PointsAnnotationType.POINTS]
    assert sorted(len(a.points) for a in dots) == [1, 1] + [40 * 30] * 4
    painted = draw_annotations(image, annotations)
    assert painted[4, 4].any() and not painted[4, 8].any()  # dots at the grid points (3.5, 3.5), (11.5, 3.5)
