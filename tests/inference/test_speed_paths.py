"""The fast paths of belief propagation and the arm model give the answers of the plain ones:
tables given as probabilities, single-precision products, shared product groups, lazy messages,
views batched, a uniform grid's shared temporal links."""

from __future__ import annotations

import numpy as np
import pytest

from plugins.inference import model
from plugins.inference.bp import (
    PairwiseMarkovNetwork,
    belief_propagation,
    belief_propagation_many,
    scaled_table,
)
from plugins.inference.model import arm_network, frame_evidence, infer_arms, temporal_links
from plugins.inference.priors import ArmPriors
from tests.inference.synthetic import arm_pose, grid_candidates, observation

LADDER = [(0, 1), (2, 3), (0, 2), (1, 3), (2, 4), (3, 5), (4, 5)]  # two frames and a half: loops


def network(rng, sizes, edges, spread=1.0, dtype=None):
    unary = [rng.normal(0.0, spread, k) for k in sizes]
    pairwise = [rng.normal(0.0, spread, (sizes[i], sizes[j])) for i, j in edges]
    scaled = None if dtype is None else [scaled_table(t, dtype) for t in pairwise]
    return PairwiseMarkovNetwork(unary, edges, pairwise, scaled)


@pytest.mark.parametrize("sizes", [[30, 150, 40, 120], [400, 400, 300, 350]])
def test_tree_from_tables_as_probabilities_equals_the_joint(sizes):
    rng = np.random.default_rng(len(sizes) + sizes[0])
    plain = network(rng, sizes, [(0, 1), (2, 3)], spread=3.0)
    given = PairwiseMarkovNetwork(plain.log_unary, plain.edges, plain.log_pairwise,
                                  [scaled_table(t) for t in plain.log_pairwise])
    for a, b in zip(belief_propagation(plain, schedule="tree").log_beliefs,
                    belief_propagation(given, schedule="tree").log_beliefs, strict=True):
        np.testing.assert_allclose(np.exp(a), np.exp(b), atol=1e-12)


def test_tree_products_near_underflow_fall_back_to_the_joint():
    # The wrist state every elbow state favours has evidence e^-700: with the product path's two
    # separate shifts the margins total ~1e-304 and the other wrist state (e^-100 of it) would
    # underflow to log 0; the joint's single shift keeps it.
    k = 70  # a table large enough for the product path
    unary = [np.r_[0.0, np.full(k - 1, -50.0)], np.r_[0.0, np.full(k - 1, -700.0)]]
    table = np.zeros((k, k))
    table[:, 0] = -800.0
    plain = PairwiseMarkovNetwork(unary, [(0, 1)], [table])
    given = PairwiseMarkovNetwork(unary, [(0, 1)], [table], [scaled_table(table)])
    want = belief_propagation(plain, schedule="tree").log_beliefs
    got = belief_propagation(given, schedule="tree").log_beliefs
    np.testing.assert_allclose(want[1][0], -100.0 - np.log(k - 1), atol=1e-9)
    for a, b in zip(want, got, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_lazy_pair_messages_are_log_belief_minus_evidence():
    unary = [np.array([0.0, -np.inf, 1.0]), np.array([0.5, 0.0])]
    net = PairwiseMarkovNetwork(unary, [(0, 1)], [np.log(np.array([[0.9, 0.1], [0.5, 0.5], [0.2, 0.8]]))])
    result = belief_propagation(net, schedule="tree")
    assert sorted(result.log_messages) == [(0, 1), (1, 0)]
    into_zero = result.log_messages[(1, 0)]
    assert into_zero[1] == -np.inf
    np.testing.assert_allclose(into_zero[[0, 2]], result.log_beliefs[0][[0, 2]] - unary[0][[0, 2]])
    with pytest.raises(KeyError):
        result.log_messages[(0, 0)]


@pytest.mark.parametrize("sizes", [[4, 6, 5, 3, 4, 6], [130, 140, 135, 130, 132, 131]])
def test_single_precision_products_agree_with_double(sizes):
    # Stacked (small K) and per-edge (K > 128) paths.
    rng = np.random.default_rng(sizes[0])
    double = network(rng, sizes, LADDER, spread=1.0)
    single = PairwiseMarkovNetwork(double.log_unary, double.edges, double.log_pairwise,
                                   [scaled_table(t, np.float32) for t in double.log_pairwise])
    a = belief_propagation(double, schedule="sequential", tolerance=1e-6, max_iterations=200)
    b = belief_propagation(single, schedule="sequential", tolerance=1e-6, max_iterations=200)
    assert a.converged and b.converged
    for x, y in zip(a.beliefs, b.beliefs, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-5)
        assert np.argmax(x) == np.argmax(y)


def test_views_sharing_a_table_object_share_one_product_and_agree():
    # Per-edge path (K > 128), two networks whose every table is the same object (as temporal
    # links are across views): the grouped products must equal each network run alone.
    rng = np.random.default_rng(5)
    sizes = [130, 131, 132, 133, 130, 131]
    first = network(rng, sizes, LADDER, dtype=np.float64)
    second = PairwiseMarkovNetwork([u + rng.normal(0, 0.5, len(u)) for u in first.log_unary],
                                   first.edges, first.log_pairwise, first.scaled_pairwise)
    together = belief_propagation_many([first, second], tolerance=1e-9, max_iterations=200)
    for net, joint in zip((first, second), together, strict=True):
        alone = belief_propagation(net, schedule="sequential", tolerance=1e-9, max_iterations=200)
        assert joint.iterations == alone.iterations
        for x, y in zip(alone.beliefs, joint.beliefs, strict=True):
            np.testing.assert_allclose(x, y, atol=1e-12)


def test_uniform_grid_links_are_one_table_equal_to_each_joint_computed_alone():
    pose = arm_pose({"l": 0.5, "r": 0.6}, {"l": 1.0, "r": 1.2})
    before, after = (frame_evidence(observation(pose, frame=f), model.EvidenceParams()) for f in (0, 1))
    links = temporal_links(before, after, 0.25)
    assert all(link is links[0] for link in links)
    grid = grid_candidates()
    sigma = 0.25 * before.person.unit
    squared = ((grid[:, None] - grid[None]) ** 2).sum(axis=2)
    np.testing.assert_allclose(links[0], -squared / (2 * sigma**2))


def test_window_inference_with_single_precision_tables_matches_double(monkeypatch):
    rng = np.random.default_rng(3)
    points = grid_candidates(step=20)
    priors = {"front": ArmPriors.uniform("front"), "left": ArmPriors.uniform("left")}
    for table in priors["left"].tables.values():
        table *= rng.uniform(0.5, 1.5, table.shape)
    poses = [arm_pose({"l": 0.4 + 0.05 * t, "r": 0.6}, {"l": 1.0, "r": 1.1 + 0.05 * t}) for t in range(5)]

    def estimate():
        evidences = [frame_evidence(observation(p, frame=t, candidates=points), model.EvidenceParams())
                     for t, p in enumerate(poses)]
        return infer_arms(evidences, priors, output_index=2)

    single = estimate()
    monkeypatch.setattr(model, "LOOPY_TABLE_DTYPE", np.float64)
    double = estimate()
    assert single.view == double.view and single.chosen == double.chosen
    assert single.iterations == double.iterations
    for name in single.beliefs:
        np.testing.assert_allclose(single.beliefs[name], double.beliefs[name], atol=1e-5)
    evidences = [frame_evidence(observation(p, frame=t, candidates=points), model.EvidenceParams())
                 for t, p in enumerate(poses)]
    assert arm_network(evidences, priors["front"], scaled=True).scaled_pairwise is not None
