"""Belief propagation against brute-force enumeration and pgmpy's exact inference."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from plugins.inference import bp
from plugins.inference.bp import (
    PairwiseMarkovNetwork,
    belief_propagation,
    belief_propagation_many,
    map_configuration,
)


def random_network(rng, sizes, edges, strength=1.0):
    unary = [rng.normal(0.0, strength, k) for k in sizes]
    pairwise = [rng.normal(0.0, strength, (sizes[i], sizes[j])) for i, j in edges]
    return PairwiseMarkovNetwork(unary, edges, pairwise)


def brute_force(network):
    """Exact marginals, max-marginals and the joint maximiser by enumerating every configuration."""
    grids = np.meshgrid(*[np.arange(k) for k in network.sizes], indexing="ij")
    log_joint = np.zeros(network.sizes)
    for i, u in enumerate(network.log_unary):
        log_joint = log_joint + u[grids[i]]
    for (i, j), table in zip(network.edges, network.log_pairwise, strict=True):
        log_joint = log_joint + table[grids[i], grids[j]]
    joint = np.exp(log_joint - log_joint.max())
    joint /= joint.sum()
    marginals, max_marginals = [], []
    for i in range(network.n_nodes):
        axes = tuple(a for a in range(network.n_nodes) if a != i)
        marginals.append(joint.sum(axis=axes))
        mm = joint.max(axis=axes)
        max_marginals.append(mm / mm.sum())
    best = np.unravel_index(np.argmax(log_joint), network.sizes)
    return marginals, max_marginals, np.array(best)


TREES = [
    ([3, 4, 2, 5], [(0, 1), (1, 2), (1, 3)]),
    ([2, 3, 4, 3, 2], [(0, 1), (1, 2), (2, 3), (3, 4)]),
    ([4, 2, 3, 3, 2, 3], [(2, 0), (0, 1), (0, 3), (3, 4), (5, 3)]),
    ([3, 3, 4, 2], [(0, 1), (2, 3)]),  # a forest: two chains, like the single-frame arm model
]


@pytest.mark.parametrize(("sizes", "edges"), TREES)
@pytest.mark.parametrize("schedule", ["tree", "flooding", "sequential"])
def test_sum_product_on_trees_equals_enumeration(sizes, edges, schedule):
    network = random_network(np.random.default_rng(len(sizes)), sizes, edges, strength=1.5)
    exact, _, _ = brute_force(network)
    result = belief_propagation(network, schedule=schedule, tolerance=1e-12, max_iterations=100)
    assert result.converged
    for got, want in zip(result.beliefs, exact, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-9)
    if schedule == "tree":
        assert result.iterations == 1
    if schedule == "sequential":
        assert result.iterations == 2  # exact after one sweep; the second finds no change


@pytest.mark.parametrize(("sizes", "edges"), TREES)
def test_max_product_on_trees_finds_the_joint_maximiser(sizes, edges):
    network = random_network(np.random.default_rng(7 + len(sizes)), sizes, edges, strength=1.5)
    _, exact_max, best = brute_force(network)
    result = belief_propagation(network, mode="max", schedule="tree")
    for got, want in zip(result.beliefs, exact_max, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-9)
    np.testing.assert_array_equal(map_configuration(network, result), best)


def test_map_configuration_breaks_ties_consistently():
    # Two equally good joint configurations (0,0) and (1,1): argmax of each max-marginal alone could
    # pick the inconsistent (0,1); back-tracking must not.
    same = np.log(np.array([[1.0, 1e-3], [1e-3, 1.0]]))
    network = PairwiseMarkovNetwork([np.zeros(2), np.zeros(2)], [(0, 1)], [same])
    states = map_configuration(network, belief_propagation(network, mode="max", schedule="tree"))
    assert states[0] == states[1]


def test_tree_schedule_refuses_loops():
    network = random_network(np.random.default_rng(0), [2, 2, 2], [(0, 1), (1, 2), (2, 0)])
    with pytest.raises(ValueError, match="loops"):
        belief_propagation(network, schedule="tree")


def test_agrees_with_pgmpy_on_a_tree():
    pytest.importorskip("pgmpy")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from pgmpy.factors.discrete import DiscreteFactor
        from pgmpy.inference import BeliefPropagation
        from pgmpy.models import DiscreteMarkovNetwork

    sizes, edges = [5, 7, 4, 6, 3], [(0, 1), (1, 2), (1, 3), (3, 4)]
    network = random_network(np.random.default_rng(3), sizes, edges, strength=2.0)
    model = DiscreteMarkovNetwork([(f"n{i}", f"n{j}") for i, j in edges])
    for i, u in enumerate(network.log_unary):
        model.add_factors(DiscreteFactor([f"n{i}"], [sizes[i]], np.exp(u)))
    for (i, j), table in zip(edges, network.log_pairwise, strict=True):
        model.add_factors(DiscreteFactor([f"n{i}", f"n{j}"], [sizes[i], sizes[j]], np.exp(table)))
    reference = BeliefPropagation(model).query(
        [f"n{i}" for i in range(len(sizes))], joint=False, show_progress=False
    )
    result = belief_propagation(network, schedule="tree")
    for i, got in enumerate(result.beliefs):
        np.testing.assert_allclose(got, reference[f"n{i}"].values, atol=1e-6)


LOOPY = [
    ([3, 3, 3, 3], [(0, 1), (1, 2), (2, 3), (3, 0)]),  # a 4-cycle
    ([2, 3, 2, 3, 2, 3], [(0, 1), (1, 2), (3, 4), (4, 5), (0, 3), (1, 4), (2, 5)]),  # a 2×3 ladder
]


@pytest.mark.parametrize("schedule", ["flooding", "sequential"])
@pytest.mark.parametrize(("sizes", "edges"), LOOPY)
def test_loopy_bp_converges_close_to_enumeration(sizes, edges, schedule):
    # Loopy BP is not exact. With weak couplings (|log P_ij| ~ 0.3) on short loops its beliefs are
    # within 0.02 of the true marginals (Yedidia et al.); we check that documented tolerance.
    rng = np.random.default_rng(11)
    unary = [rng.normal(0.0, 1.0, k) for k in sizes]
    pairwise = [rng.normal(0.0, 0.3, (sizes[i], sizes[j])) for i, j in edges]
    network = PairwiseMarkovNetwork(unary, edges, pairwise)
    exact, _, _ = brute_force(network)
    result = belief_propagation(network, schedule=schedule, tolerance=1e-8, max_iterations=200)
    assert result.converged and result.iterations < 50
    for got, want in zip(result.beliefs, exact, strict=True):
        np.testing.assert_allclose(got, want, atol=0.02)


def test_damping_reaches_the_same_fixed_point():
    sizes, edges = LOOPY[1]
    rng = np.random.default_rng(5)
    network = PairwiseMarkovNetwork(
        [rng.normal(0, 1, k) for k in sizes], edges,
        [rng.normal(0, 0.5, (sizes[i], sizes[j])) for i, j in edges],
    )
    plain = belief_propagation(network, tolerance=1e-10, max_iterations=500)
    damped = belief_propagation(network, tolerance=1e-10, max_iterations=500, damping=0.5)
    assert plain.converged and damped.converged
    for a, b in zip(plain.beliefs, damped.beliefs, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-6)


def test_history_records_beliefs_per_iteration():
    sizes, edges = LOOPY[0]
    network = random_network(np.random.default_rng(2), sizes, edges, strength=0.5)
    result = belief_propagation(network, record=[0, 2], tolerance=1e-9)
    assert set(result.history) == {0, 2}
    assert result.history[0].shape == (result.iterations + 1, 3)
    unary_only = np.exp(network.log_unary[0] - np.logaddexp.reduce(network.log_unary[0]))
    np.testing.assert_allclose(result.history[0][0], unary_only)
    np.testing.assert_allclose(result.history[2][-1], result.beliefs[2])
    np.testing.assert_allclose(result.history[0].sum(axis=1), 1.0)


def test_forbidden_states_keep_zero_belief():
    unary = [np.array([0.0, -np.inf, 0.0]), np.zeros(2)]
    network = PairwiseMarkovNetwork(unary, [(0, 1)], [np.zeros((3, 2))])
    result = belief_propagation(network, schedule="tree")
    assert result.beliefs[0][1] == 0.0
    np.testing.assert_allclose(result.beliefs[0], [0.5, 0.0, 0.5])


def test_rejects_mismatched_tables():
    with pytest.raises(ValueError, match="expected"):
        PairwiseMarkovNetwork([np.zeros(2), np.zeros(3)], [(0, 1)], [np.zeros((3, 2))])


def test_sequential_and_flooding_reach_the_same_loopy_fixed_point():
    sizes, edges = LOOPY[1]
    rng = np.random.default_rng(9)
    network = PairwiseMarkovNetwork(
        [rng.normal(0, 1, k) for k in sizes], edges,
        [rng.normal(0, 0.5, (sizes[i], sizes[j])) for i, j in edges],
    )
    flooding = belief_propagation(network, tolerance=1e-11, max_iterations=500)
    sequential = belief_propagation(network, schedule="sequential", tolerance=1e-11)
    assert sequential.iterations < flooding.iterations
    for a, b in zip(flooding.beliefs, sequential.beliefs, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-7)


def test_networks_solved_together_agree_with_separate_runs():
    sizes, edges = LOOPY[1]
    rng = np.random.default_rng(13)
    # Couplings of different strengths converge in different numbers of sweeps; each network
    # must stop where it would alone.
    networks = [random_network(rng, sizes, edges, strength=s) for s in (0.3, 1.0, 1.5)]
    together = belief_propagation_many(networks, tolerance=1e-8, record=[0, 4])
    counts = set()
    for network, joint in zip(networks, together, strict=True):
        alone = belief_propagation(network, schedule="sequential", tolerance=1e-8, record=[0, 4])
        assert joint.converged and joint.iterations == alone.iterations
        counts.add(joint.iterations)
        for a, b in zip(alone.beliefs, joint.beliefs, strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)
        np.testing.assert_allclose(joint.history[4], alone.history[4], atol=1e-12)
    assert len(counts) > 1
    other = random_network(rng, [3, 3, 2, 3, 2, 3], edges)
    with pytest.raises(ValueError, match="same edges"):
        belief_propagation_many([networks[0], other])


@pytest.mark.parametrize("spread", [1.0, 400.0])
def test_large_state_sets_take_the_per_edge_path_exactly(spread):
    # More than 128 states per node: tables are scaled per edge instead of stacked; a spread of
    # 400 puts entries more than 700 nats apart, which needs per-row scaling.
    sizes, edges = [130, 140, 135], [(0, 1), (1, 2)]
    network = random_network(np.random.default_rng(int(spread)), sizes, edges, strength=spread)
    exact = belief_propagation(network, schedule="tree")
    swept = belief_propagation(network, schedule="sequential", tolerance=1e-12)
    assert swept.iterations == 2
    for a, b in zip(exact.beliefs, swept.beliefs, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_pairs_given_as_probabilities_equal_enumeration():
    # A forest of single edges whose tables come as double-precision probabilities takes the
    # product path (no table exponentiated); it must agree with enumeration, including a forbidden state, a
    # lone node and the recorded history, and fall back exactly when the evidence is too large.
    from plugins.inference.bp import scaled_table

    sizes, edges = [3, 5, 4, 2, 6], [(0, 1), (4, 3)]
    rng = np.random.default_rng(21)
    plain = random_network(rng, sizes, edges, strength=2.0)
    unary = [u.copy() for u in plain.log_unary]
    unary[1][2] = -np.inf
    for shift in (0.0, 60.0):  # 60 nats: above the product path's largest weight
        evidence = [u + shift for u in unary]
        given = PairwiseMarkovNetwork(evidence, edges, plain.log_pairwise,
                                      [scaled_table(t) for t in plain.log_pairwise])
        layout = given.pair_layout
        assert layout is not None and layout.tables is not None and layout.shifts is not None
        products = bp._stacked_pair_products(layout, layout.tables, layout.shifts, ())
        assert (products is None) == (shift > 0)
        exact, _, _ = brute_force(PairwiseMarkovNetwork(evidence, edges, plain.log_pairwise))
        result = belief_propagation(given, schedule="tree", record=range(len(sizes)))
        for i, (got, want) in enumerate(zip(result.beliefs, exact, strict=True)):
            np.testing.assert_allclose(got, want, atol=1e-12)
            prior = np.exp(evidence[i] - np.logaddexp.reduce(evidence[i]))
            np.testing.assert_allclose(result.history[i], np.stack([prior, want]), atol=1e-12)
        assert result.log_beliefs[1][2] == -np.inf


def test_loopy_messages_give_the_beliefs():
    # Eq. (14): each belief is the node's evidence times its incoming messages, normalised.
    sizes, edges = LOOPY[1]
    networks = [random_network(np.random.default_rng(s), sizes, edges) for s in (31, 32)]
    for network, result in zip(networks, belief_propagation_many(networks, tolerance=1e-10),
                               strict=True):
        assert len(result.log_messages) == 2 * len(edges)
        for i in range(network.n_nodes):
            incoming = [result.log_messages[(k, i)] for k in network.neighbours[i]]
            assert all(len(m) == sizes[i] for m in incoming)
            log_belief = network.log_unary[i] + sum(incoming)
            np.testing.assert_allclose(result.beliefs[i],
                                       np.exp(log_belief - np.logaddexp.reduce(log_belief)),
                                       atol=1e-12)
        with pytest.raises(KeyError):
            result.log_messages[(0, 5)]


def test_shared_and_single_products_agree():
    # Above 128 states the products run per table: a table two views share is one product for
    # both messages, a view's own table a product in place; each view alone must agree.
    from plugins.inference.bp import scaled_table

    sizes, edges = [130, 140, 135], [(0, 1), (1, 2), (0, 2)]
    rng = np.random.default_rng(41)
    link = rng.normal(0, 1, (130, 140))
    shared = scaled_table(link, np.float32)
    networks = []
    for _ in range(2):
        pairwise = [link, *(rng.normal(0, 1, (sizes[i], sizes[j])) for i, j in edges[1:])]
        networks.append(PairwiseMarkovNetwork(
            [rng.normal(0, 1, k) for k in sizes], edges, pairwise,
            [shared, *(scaled_table(t, np.float32) for t in pairwise[1:])]))
    together = belief_propagation_many(networks, tolerance=1e-6)
    for network, joint in zip(networks, together, strict=True):
        alone = belief_propagation(network, schedule="sequential", tolerance=1e-6)
        assert joint.iterations == alone.iterations and joint.converged == alone.converged
        for a, b in zip(alone.beliefs, joint.beliefs, strict=True):
            np.testing.assert_allclose(a, b, atol=1e-6)


def test_per_edge_runs_together_equal_separate_runs_exactly():
    # Above 128 states, with no table shared between the networks every product is a
    # vector-matrix product as in a separate run, so each network's result — stopping at its own
    # iteration, leaving the others to go on — must equal its separate run to the bit.
    sizes, edges = [130, 140, 135, 131], [(0, 1), (1, 2), (2, 3), (3, 0)]
    rng = np.random.default_rng(43)
    networks = [random_network(rng, sizes, edges, strength=s) for s in (0.2, 0.6, 0.6, 1.0)]
    together = belief_propagation_many(networks, tolerance=1e-8, record=[1, 2])
    counts = set()
    for network, joint in zip(networks, together, strict=True):
        alone = belief_propagation(network, schedule="sequential", tolerance=1e-8, record=[1, 2])
        assert_same_run(alone, joint, (1, 2))
        counts.add(joint.iterations)
    assert len(counts) > 1


def assert_same_run(alone, joint, recorded) -> None:
    """A network's result from a batched run is its separate run's, to the bit."""
    assert (joint.iterations, joint.converged, joint.residual) == (
        alone.iterations, alone.converged, alone.residual)
    for a, b in zip(alone.log_beliefs, joint.log_beliefs, strict=True):
        np.testing.assert_array_equal(a, b)
    for node in recorded:
        np.testing.assert_array_equal(alone.history[node], joint.history[node])
    for key in alone.log_messages:
        np.testing.assert_array_equal(alone.log_messages[key], joint.log_messages[key])


@pytest.mark.parametrize("active", [[0, 1, 2], [0, 2], [1, 2], [1]])
def test_batch_products_group_messages_by_table(active):
    # A table several messages use is one matrix product, one message's a vector-matrix product
    # (they round differently); whichever networks are still iterating, each message must come
    # out as that product gives it, written in place, the padded columns left 0.
    rng = np.random.default_rng(len(active))
    width, count = 140, 4
    shared = rng.random((130, 140), dtype=np.float32)  # edge 0 in every network
    pair = rng.random((140, 120), dtype=np.float32)  # edge 1 of networks 0 and 2 only
    twice = rng.random((120, 135), dtype=np.float32)  # edges 2 and 3 of network 1
    own = [rng.random((140, 120), dtype=np.float32) for _ in range(3)]
    matrices = [[shared] * 3, [pair, own[1], pair], [own[0], twice, own[2]],
                [own[0].T.copy(), twice, own[2].T.copy()]]
    products = bp._batch_products(bp._table_uses(matrices), active, count, width,
                                  np.dtype(np.float32))
    products.weights[...] = rng.random(products.weights.shape, dtype=np.float32)
    products.multiply()
    position = {v: a for a, v in enumerate(active)}
    by_table: dict[int, list[tuple[int, int]]] = {}
    for k, per_network in enumerate(matrices):
        for v, matrix in enumerate(per_network):
            if v in position:
                by_table.setdefault(id(matrix), []).append((position[v], k))
    want = np.zeros_like(products.summed)
    tables = {id(m): m for per_network in matrices for m in per_network}
    for key, messages in by_table.items():
        matrix = tables[key]
        rows, columns = matrix.shape
        inputs = np.stack([products.weights[a, k, :rows] for a, k in messages])
        # One message: a vector-matrix product; several: one matrix product.
        results = [inputs[0] @ matrix] if len(messages) == 1 else list(inputs @ matrix)
        for (a, k), result in zip(messages, results, strict=True):
            want[a, k, :columns] = result
    np.testing.assert_array_equal(products.summed, want)
