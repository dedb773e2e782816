"""Properties of the numerical cores, and inference on bad candidates (NaN, off-image, empty)."""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from plugins.inference.bp import PairwiseMarkovNetwork, belief_propagation
from plugins.inference.limb_evidence import limb_pixel_counts, limb_pixel_counts_brute_force
from plugins.inference.nodes import SingleFrameInference
from plugins.messages import Candidates, JointCandidates, Mask
from workbench import Context


def brute_force_marginals(network: PairwiseMarkovNetwork) -> list[np.ndarray]:
    sizes = [len(u) for u in network.log_unary]
    marginals = [np.zeros(k) for k in sizes]
    for states in itertools.product(*(range(k) for k in sizes)):
        score = sum(u[s] for u, s in zip(network.log_unary, states, strict=True))
        score += sum(t[states[i], states[j]] for (i, j), t in zip(network.edges, network.log_pairwise, strict=True))
        for node, state in enumerate(states):
            marginals[node][state] += math.exp(score)
    return [m / m.sum() for m in marginals]


@st.composite
def networks(draw, tree: bool):
    n = draw(st.integers(2, 5))
    sizes = [draw(st.integers(1, 4)) for _ in range(n)]
    if tree:
        edges = [(draw(st.integers(0, i - 1)), i) for i in range(1, n)]
    else:
        pairs = list(itertools.combinations(range(n), 2))
        edges = draw(st.lists(st.sampled_from(pairs), min_size=1, max_size=len(pairs), unique=True))
    values = st.floats(-3.0, 3.0, allow_nan=False)
    unary = [np.array(draw(st.lists(values, min_size=k, max_size=k))) for k in sizes]
    pairwise = [
        np.array(draw(st.lists(values, min_size=sizes[i] * sizes[j], max_size=sizes[i] * sizes[j]))).reshape(sizes[i], sizes[j])
        for i, j in edges
    ]
    return PairwiseMarkovNetwork(unary, edges, pairwise)


@settings(max_examples=60, deadline=None)
@given(network=networks(tree=True), schedule=st.sampled_from(["flooding", "sequential", "tree"]))
def test_bp_on_random_trees_equals_brute_force(network: PairwiseMarkovNetwork, schedule: str) -> None:
    result = belief_propagation(network, schedule=schedule, max_iterations=100, tolerance=1e-12)
    for belief, exact in zip(result.beliefs, brute_force_marginals(network), strict=True):
        assert abs(belief.sum() - 1.0) < 1e-9
        np.testing.assert_allclose(belief, exact, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(network=networks(tree=False))
def test_loopy_bp_marginals_are_distributions(network: PairwiseMarkovNetwork) -> None:
    result = belief_propagation(network, schedule="sequential", max_iterations=60, damping=0.3)
    for belief in result.beliefs:
        assert np.all(belief >= 0) and abs(belief.sum() - 1.0) < 1e-9


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    width=st.floats(1.0, 9.0),
    shape=st.tuples(st.integers(8, 40), st.integers(8, 40)),
)
def test_limb_evidence_equals_the_brute_force_count(seed: int, width: float, shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(seed)
    mask = (rng.random(shape) < 0.4).astype(np.uint8)
    high = np.array([shape[1], shape[0]], float)
    starts = rng.uniform(-3, high + 3, size=(4, 2))
    ends = rng.uniform(-3, high + 3, size=(5, 2))
    fast = limb_pixel_counts(mask, starts, ends, width)
    slow = limb_pixel_counts_brute_force(mask, starts, ends, width)
    np.testing.assert_array_equal(fast, slow)


def _candidates(points: dict[str, list[tuple[float, float]]]) -> Candidates:
    return Candidates(
        strategy="detected",
        joints={
            name: JointCandidates(points=np.array(p, np.float32).reshape(-1, 2), scores=np.ones(len(p), np.float32))
            for name, p in points.items()
        },
    )


def _infer(candidates: Candidates) -> dict:
    node = SingleFrameInference(SingleFrameInference.Params(), Context(node_id="pose"))
    energy = np.zeros((240, 320), np.uint8)
    energy[80:160, 100:220] = 1
    return node.process(0, candidates=candidates, energy=Mask(mask=energy))


GIRDLE = {"shoulder_l": [(180.0, 90.0)], "shoulder_r": [(140.0, 90.0)]}


def test_nan_and_off_image_candidates_never_reach_the_pose() -> None:
    out = _infer(_candidates({
        **GIRDLE,
        "elbow_l": [(float("nan"), 100.0), (200.0, 120.0), (5000.0, -400.0)],
        "elbow_r": [(120.0, 120.0), (float("inf"), 1.0)],
        "wrist_l": [(210.0, 150.0), (float("nan"), float("nan"))],
        "wrist_r": [(110.0, 150.0), (-900.0, 30.0)],
    }))
    for person in out["pose2d"].people:
        for name, joint in person.joints.items():
            assert math.isfinite(joint.x) and math.isfinite(joint.y), name
            assert -1 <= joint.x <= 321 and -1 <= joint.y <= 241, name


def test_an_empty_candidate_set_for_a_joint_gives_a_pose_without_it() -> None:
    out = _infer(_candidates({**GIRDLE, "elbow_l": [], "elbow_r": [(120.0, 120.0)], "wrist_l": [(210.0, 150.0)], "wrist_r": [(110.0, 150.0)]}))
    joints = {name for person in out["pose2d"].people for name in person.joints}
    assert "elbow_l" not in joints
    assert set(out) == {"pose2d", "view", "beliefs"}
