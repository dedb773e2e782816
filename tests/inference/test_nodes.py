"""The inference nodes as the executor calls them: messages in, one message per port out."""

from __future__ import annotations

import numpy as np
import pytest

from plugins.inference.nodes import (
    MultiFrameInference,
    SingleFrameInference,
    observation_from_messages,
    usable_candidates,
)
from plugins.inference.priors import default_prior_paths
from plugins.messages import Candidates, JointCandidates, Mask, Pose2D, ViewLabel
from plugins.messages.inference import BeliefHistory, Beliefs
from tests.inference.synthetic import (
    SHOULDERS,
    UPPER,
    draw_energy,
    grid_candidates,
    random_pose,
    truth_priors,
)
from workbench import Context, InputError

ARMS = ("elbow_l", "elbow_r", "wrist_l", "wrist_r")


@pytest.fixture(scope="module")
def prior_file(tmp_path_factory):
    rng = np.random.default_rng(0)
    path = tmp_path_factory.mktemp("priors") / "front.npz"
    truth_priors([random_pose(rng) for _ in range(2000)]).save(path)
    return str(path)


def messages(pose, frame=0, girdle=True):
    points = grid_candidates().astype(np.float32)
    joints = {name: JointCandidates(points=points, scores=np.ones(len(points))) for name in ARMS}
    if girdle:
        for side in "lr":
            joints[f"shoulder_{side}"] = JointCandidates(points=SHOULDERS[side][None], scores=[1.0])
    return (Candidates(frame=frame, strategy="uniform", joints=joints),
            Mask(frame=frame, mask=draw_energy(pose)))


def test_single_frame_node_outputs_the_arms_view_and_beliefs(prior_file):
    params = SingleFrameInference.Params(priors={"front": prior_file}, views=["front"])
    node = SingleFrameInference(params, Context(node_id="infer"))
    pose = random_pose(np.random.default_rng(7))
    candidates, energy = messages(pose)
    out = node.process(0, candidates=candidates, energy=energy)
    assert set(out) == {"pose2d", "view", "beliefs"}
    assert isinstance(out["pose2d"], Pose2D) and isinstance(out["view"], ViewLabel)
    joints = out["pose2d"].people[0].joints
    assert set(joints) == {*ARMS, "shoulder_l", "shoulder_r"}
    assert out["view"].view == "front"
    beliefs = out["beliefs"]
    assert isinstance(beliefs, Beliefs) and set(beliefs.joints) == set(ARMS)
    for name in ARMS:
        belief = beliefs.joints[name]
        assert belief.belief.sum() == pytest.approx(1.0, abs=1e-4)
        chosen = belief.points[belief.chosen]
        position = np.array([joints[name].x, joints[name].y])
        if name.startswith("wrist"):
            assert tuple(position) == pytest.approx(tuple(chosen))
        else:  # refined about the chosen candidate
            reach = params.elbow_refine_radius * np.linalg.norm(SHOULDERS["l"] - SHOULDERS["r"])
            assert np.linalg.norm(position - chosen) <= reach + 1e-9
    elbow = np.array([joints["elbow_l"].x, joints["elbow_l"].y])
    assert np.linalg.norm(elbow - pose["elbow_l"]) < 0.5 * UPPER
    assert Beliefs.decode(beliefs.encode()) == beliefs


def test_missing_girdle_gives_empty_messages(prior_file):
    params = SingleFrameInference.Params(priors={"front": prior_file}, views=["front"])
    node = SingleFrameInference(params, Context(node_id="infer"))
    candidates, energy = messages(random_pose(np.random.default_rng(1)), girdle=False)
    out = node.process(0, candidates=candidates, energy=energy)
    assert out["pose2d"].people == [] and out["beliefs"].joints == {}
    assert out["view"].view == "other"


def test_multi_frame_node_reports_the_window_centre_with_history(prior_file):
    params = MultiFrameInference.Params(priors={"front": prior_file}, views=["front"], window=3,
                                        history_joints=ARMS)
    node = MultiFrameInference(params, Context(node_id="multi"))
    assert node.window().size == 3 and node.window().before == 1
    pose = random_pose(np.random.default_rng(2))
    pairs = [messages(pose, frame=f) for f in range(3)]
    out = node.process(1, candidates=[c for c, _ in pairs], energy=[e for _, e in pairs])
    assert set(out) == {"pose2d", "view", "beliefs", "history"}
    history = out["history"]
    assert isinstance(history, BeliefHistory) and set(history.joints) == set(ARMS)
    iterations = out["beliefs"].iterations
    assert 1 <= iterations <= 10 and out["beliefs"].converged
    assert history.joints["wrist_l"].shape == (iterations + 1, len(grid_candidates()))
    # At the end of a stream the window is clipped; the node still answers for its frame.
    node.params.history_joints = ["wrist_r"]
    out = node.process(2, candidates=[c for c, _ in pairs[1:]], energy=[e for _, e in pairs[1:]])
    assert out["pose2d"].people and out["pose2d"].people[0].joints["wrist_l"]
    assert set(out["history"].joints) == {"wrist_r"}


def test_a_missing_prior_file_is_an_input_error(tmp_path):
    params = SingleFrameInference.Params(priors={"front": str(tmp_path / "none.npz")}, views=["front"])
    with pytest.raises(InputError, match="none.npz"):
        SingleFrameInference(params, Context(node_id="infer"))


def test_default_params_load_the_shipped_tables():
    if not all(path.is_file() for path in default_prior_paths().values()):
        pytest.skip("the shipped prior tables are not there")
    node = SingleFrameInference(SingleFrameInference.Params(), Context(node_id="infer"))
    assert set(node.priors) == {"front", "left", "right"}


def test_usable_candidates_drop_non_finite_and_off_image_points():
    joint = JointCandidates(
        points=np.array([[10, 10], [np.nan, 5], [5, np.inf], [-0.5, 240.5], [-3, 10], [10, 250],
                         [321, 0], [50, 60]], np.float32),
        scores=np.array([1, 1, 1, 1, 1, 1, 1, np.nan], np.float32),
    )
    ((points, scores),) = usable_candidates([joint], (240, 320))
    # Within the 1-px margin stays; NaN/inf positions, a NaN score and far-off points go.
    np.testing.assert_array_equal(points, [[10, 10], [-0.5, 240.5], [321, 0]])
    assert points.dtype == np.float64 and len(scores) == 3


def test_unusable_girdle_candidates_are_dropped_before_the_person_frame():
    candidates, energy = messages(random_pose(np.random.default_rng(3)))
    left = candidates.joints["shoulder_l"]
    # The best-scored left shoulder is NaN: the next one must fix the person frame.
    candidates.joints["shoulder_l"] = JointCandidates(
        points=np.vstack([[np.nan, np.nan], left.points]).astype(np.float32),
        scores=np.array([9.0, 1.0], np.float32),
    )
    observation = observation_from_messages(candidates, energy)
    assert observation is not None
    np.testing.assert_array_equal(observation.shoulders["l"], SHOULDERS["l"][None])
    candidates.joints["shoulder_r"] = JointCandidates(
        points=np.array([[1e4, -1e4]], np.float32), scores=np.ones(1, np.float32)
    )
    assert observation_from_messages(candidates, energy) is None


def test_a_joint_left_without_usable_candidates_is_a_missing_joint(prior_file):
    params = MultiFrameInference.Params(priors={"front": prior_file}, views=["front"], window=3)
    node = MultiFrameInference(params, Context(node_id="multi"))
    pose = random_pose(np.random.default_rng(4))
    pairs = [messages(pose, frame=f) for f in range(3)]
    bad = pairs[1][0].joints["wrist_r"]
    pairs[1][0].joints["wrist_r"] = JointCandidates(
        points=np.full_like(bad.points, np.nan), scores=bad.scores
    )
    out = node.process(1, candidates=[c for c, _ in pairs], energy=[e for _, e in pairs])
    assert out["pose2d"].people == [] and out["view"].view == "other"
    # Its neighbours still infer, from the frames that remain usable.
    out = node.process(0, candidates=[c for c, _ in pairs[:2]], energy=[e for _, e in pairs[:2]])
    assert out["pose2d"].people


def test_skin_blob_wrists_and_girdle_scores_reach_the_model():
    candidates, energy = messages(random_pose(np.random.default_rng(5)))
    candidates.joints["wrist_l"] = JointCandidates(
        points=np.array([[150, 150], [170, 150], [190, 150]], np.float32),
        scores=np.array([1.6, 0.9, 1.0], np.float32),  # a skin hand (1 + likelihood), two by motion
    )
    candidates.joints["shoulder_r"] = JointCandidates(
        points=np.array([[130, 85], SHOULDERS["r"]], np.float32), scores=np.array([0.4, 1.0], np.float32)
    )
    observation = observation_from_messages(candidates, energy)
    np.testing.assert_array_equal(observation.hands["wrist_l"], [True, False, False])
    assert not observation.hands["wrist_r"].any()  # uniform candidates score 1: none is a hand
    np.testing.assert_array_equal(observation.shoulders["r"][0], SHOULDERS["r"])
    np.testing.assert_allclose(observation.shoulder_scores["r"], [1.0, 0.4])


def test_arms_held_still_are_found_from_the_foreground(prior_file):
    params = SingleFrameInference.Params(priors={"front": prior_file}, views=["front"])
    node = SingleFrameInference(params, Context(node_id="infer"))
    rng = np.random.default_rng(11)
    found = {"with": 0, "without": 0}
    for _ in range(6):
        pose = random_pose(rng)
        candidates, silhouette = messages(pose)
        still = Mask(frame=0, mask=np.zeros_like(silhouette.mask))  # nothing moved
        for key, foreground in (("with", silhouette), ("without", None)):
            joints = node.process(0, candidates=candidates, energy=still, foreground=foreground)["pose2d"].people[0].joints
            errors = [np.hypot(joints[j].x - pose[j][0], joints[j].y - pose[j][1]) for j in ARMS]
            found[key] += max(errors) < 0.5 * UPPER
    assert found["with"] >= 3 and found["without"] <= 1  # measured: 4 and 0 of 6
