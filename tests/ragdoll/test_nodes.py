from __future__ import annotations

import numpy as np

from plugins.messages import JOINTS, BodyPart, BodyPartHints, PersonHints
from plugins.ragdoll.nodes import PybulletRagdollNode, PymunkRagdollNode
from plugins.ragdoll.rays import assumed_camera
from workbench import Context
from workbench.foxglove import SceneUpdate


def _hints(frame: int, walk: np.ndarray, people: list[int]) -> BodyPartHints:
    camera = assumed_camera(640, 480)
    out = []
    for pid in people:
        j = walk[frame % len(walk)] + np.array([1.2 * pid - 0.6, 0.0, 0.0])
        px = camera.project(camera.to_camera(j + np.array([0.0, -1.0, -5.0])))
        out.append(PersonHints(id=pid, parts=[BodyPart(name=n, x=float(x), y=float(y)) for n, (x, y) in zip(JOINTS, px, strict=True)]))
    return BodyPartHints(frame=frame, people=out)


def test_two_people_get_two_ragdolls_with_their_own_labels_and_unseen_ones_go(tmp_path):
    from plugins.mocap import load_clip

    walk = load_clip("walk").resample(30.0).joint_positions()
    for node_type in (PybulletRagdollNode, PymunkRagdollNode):
        params = node_type.Params(cache_dir=str(tmp_path), actions=["stand", "walk", "run"], max_unseen=2)
        node = node_type(params, Context(node_id="ragdoll"))
        try:
            for frame in range(12):
                out = node.process(frame, hints=_hints(frame, walk, [0, 1]))
            assert sorted(p.id for p in out["pose3d"].people) == [0, 1]
            assert sorted(a.id for a in out["action"].people) == [0, 1]
            assert {a.label for a in out["action"].people} <= {"stand", "walk", "run"}
            assert isinstance(out["scene"], SceneUpdate) and len(out["scene"].entities) == 2
            left, right = (np.array([[j.x, j.y, j.z] for j in p.joints.values()]) for p in out["pose3d"].people)
            assert left[:, 0].mean() < right[:, 0].mean()  # each ragdoll followed its own person
            assert set(out["pose3d"].people[0].joints) == set(JOINTS)
            for frame in range(12, 16):
                out = node.process(frame, hints=_hints(frame, walk, [1]))
            assert list(node.people) == [1]
        finally:
            node.close()
