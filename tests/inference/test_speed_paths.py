"""The fast paths of belief propagation and the arm model give the answers of the plain ones:
stacked pairs and probability-space trees, tables given as probabilities, single-precision
products, shared product groups, lazy messages, views batched, a uniform grid's shared temporal
links; the arm model's tabulated logistics and in-place tables, to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from plugins.inference import bp, model
from plugins.inference.bp import (
    PairwiseMarkovNetwork,
    belief_propagation,
    belief_propagation_many,
    scaled_table,
)
from plugins.inference.limb_evidence import Limb, MotionPixelSums, band_contrast, limb_counts
from plugins.inference.model import (
    FrameEvidence,
    arm_network,
    frame_evidence,
    infer_arms,
    temporal_links,
)
from plugins.inference.priors import ArmPriors
from tests.inference.synthetic import arm_pose, grid_candidates, observation
from tests.inference.test_bp import assert_same_run, brute_force

LADDER = [(0, 1), (2, 3), (0, 2), (1, 3), (2, 4), (3, 5), (4, 5)]  # two frames and a half: loops


def network(rng, sizes, edges, spread=1.0, dtype=None):
    unary = [rng.normal(0.0, spread, k) for k in sizes]
    pairwise = [rng.normal(0.0, spread, (sizes[i], sizes[j])) for i, j in edges]
    scaled = None if dtype is None else [scaled_table(t, dtype) for t in pairwise]
    return PairwiseMarkovNetwork(unary, edges, pairwise, scaled)


@pytest.mark.parametrize(("sizes", "edges"), [([30, 150, 40, 120], [(0, 1), (2, 3)]),
                                             ([400, 400, 300, 350], [(0, 1), (2, 3)]),
                                             ([14, 14, 77, 80], [(0, 2), (1, 3), (2, 3)])])
def test_tree_from_tables_as_probabilities_equals_log_tables(sizes, edges):
    rng = np.random.default_rng(len(sizes) + sizes[0])
    plain = network(rng, sizes, edges, spread=3.0)
    given = PairwiseMarkovNetwork(plain.log_unary, plain.edges, plain.log_pairwise,
                                  [scaled_table(t) for t in plain.log_pairwise])
    for a, b in zip(belief_propagation(plain, schedule="tree").log_beliefs,
                    belief_propagation(given, schedule="tree").log_beliefs, strict=True):
        np.testing.assert_allclose(np.exp(a), np.exp(b), atol=1e-12)


def test_tree_products_near_underflow_fall_back_to_the_log_space_path():
    # The wrist state every elbow state favours has evidence e^-700: in probability space, with
    # separate shifts for evidence and table, the beliefs total ~1e-304 and the other wrist state
    # (e^-100 of it) would underflow to log 0; the log-space path keeps it.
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


def assert_exact_tree_run(net, result, atol=1e-12):
    """Beliefs equal enumeration, history its normalised evidence and then those beliefs."""
    exact, _, _ = brute_force(net)
    for got, want in zip(result.beliefs, exact, strict=True):
        np.testing.assert_allclose(got, want, atol=atol)
    for i, history in result.history.items():
        prior = np.exp(net.log_unary[i] - np.logaddexp.reduce(net.log_unary[i]))
        np.testing.assert_allclose(history, np.stack([prior, exact[i]]), atol=atol)


def assert_messages_equal_the_sweep(net, result):
    """Messages equal the sequential schedule's (exact on a forest after one sweep), up to a
    constant factor."""
    swept = belief_propagation(net, schedule="sequential", tolerance=1e-12)
    assert set(result.log_messages) == set(swept.log_messages)
    for key, want in swept.log_messages.items():
        got = result.log_messages[key]
        np.testing.assert_allclose(np.exp(got - got.max()), np.exp(want - want.max()), atol=1e-12)


# Pairs of different shapes (padded), either orientation, and a lone node: the stacked path.
PAIRS = ([3, 5, 4, 2, 6], [(0, 1), (4, 3)])
# The single-frame model with its wrists' edge (one chain of four), and a star: probability space.
TREES = [([4, 5, 7, 6], [(0, 2), (1, 3), (2, 3)]), ([3, 4, 2, 5, 3], [(0, 1), (0, 2), (0, 3), (3, 4)])]


@pytest.mark.parametrize(("sizes", "edges"), [PAIRS, *TREES])
def test_fast_tree_paths_equal_enumeration_and_the_sweep(sizes, edges):
    net = network(np.random.default_rng(len(edges)), sizes, edges, spread=2.0)
    assert (net.pair_layout is not None) == (edges == PAIRS[1])
    result = belief_propagation(net, schedule="tree", record=range(len(sizes)))
    assert_exact_tree_run(net, result)
    assert_messages_equal_the_sweep(net, result)


@pytest.mark.parametrize(("sizes", "edges"), [PAIRS, *TREES])
def test_fast_tree_paths_outside_their_range_fall_back_exactly(sizes, edges):
    net = network(np.random.default_rng(7), sizes, edges)
    # Evidence of +800 nats overflows the stacked pairs' unshifted joint: probability space.
    raised = PairwiseMarkovNetwork([u + 800.0 for u in net.log_unary], edges, net.log_pairwise)
    if raised.pair_layout is not None:
        assert bp._stacked_pair_marginals(raised.pair_layout, ()) is None
    # A table peaking 1500 nats above its other entries where the evidence forbids it (−1600):
    # with both shifted to peak 1 every product underflows, and the log-space path answers.
    tables = [t.copy() for t in net.log_pairwise]
    tables[0][0, 0] += 1500.0
    unary = [u.copy() for u in net.log_unary]
    unary[edges[0][0]][0] -= 1600.0
    peaked = PairwiseMarkovNetwork(unary, edges, tables)
    assert bp._tree_marginals(peaked, ()) is None
    for shifted in (raised, peaked):
        assert_exact_tree_run(shifted, belief_propagation(shifted, schedule="tree", record=[0]),
                              atol=1e-9)


def test_forbidden_states_take_zero_belief_on_the_fast_tree_paths():
    for sizes, edges in (PAIRS, TREES[0]):
        net = network(np.random.default_rng(1), sizes, edges)
        unary = [u.copy() for u in net.log_unary]
        unary[0][1] = -np.inf
        result = belief_propagation(PairwiseMarkovNetwork(unary, edges, net.log_pairwise),
                                    schedule="tree")
        assert result.beliefs[0][1] == 0.0
        assert result.log_beliefs[0][1] == -np.inf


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


def in_place_sweep(net, schedule, mode, iterations):
    """Loopy BP as :func:`belief_propagation` describes it: Eq. (13) in log space one message at a
    time, each reading the messages as they stand (``flooding``: as the iteration found them);
    ``sequential`` by source in reverse breadth-first order, then forward."""
    rank = {node: r for r, node in enumerate(bp._tree_parents(net)[0])}
    tables = {(i, j): t for (i, j), t in zip(net.edges, net.log_pairwise, strict=True)}
    tables.update({(j, i): t.T for (i, j), t in zip(net.edges, net.log_pairwise, strict=True)})
    sweep = [*sorted(tables, key=lambda key: (-rank[key[0]], -rank[key[1]])),
             *sorted(tables, key=lambda key: (rank[key[0]], rank[key[1]]))]
    messages = {key: np.zeros(net.sizes[key[1]]) for key in tables}
    reduce = np.logaddexp.reduce if mode == "sum" else np.maximum.reduce
    for _ in range(iterations):
        given = dict(messages)
        for src, dst in (list(tables) if schedule == "flooding" else sweep):
            read = given if schedule == "flooding" else messages
            inputs = net.log_unary[src] + sum(read[(k, src)] for k in net.neighbours[src] if k != dst)
            message = reduce(inputs[:, None] + tables[(src, dst)], axis=0)
            messages[(src, dst)] = message - message.max()
    return messages


@pytest.mark.parametrize("schedule", ["sequential", "flooding"])
@pytest.mark.parametrize("mode", ["sum", "max"])
@pytest.mark.parametrize("iterations", [1, 2, 3])
def test_batched_messages_are_the_in_place_sweeps(schedule, mode, iterations):
    # Each update writes its own row and reads each message's latest row by then: the messages
    # after any number of iterations (not converged yet) are the one-at-a-time sweep's.
    net = network(np.random.default_rng(iterations), [3, 5, 4, 6, 2, 5], [*LADDER, (1, 4)],
                  spread=1.5, dtype=np.float64)
    result = belief_propagation(net, mode=mode, schedule=schedule, max_iterations=iterations,
                                tolerance=0.0)
    assert result.iterations == iterations and not result.converged
    for key, want in in_place_sweep(net, schedule, mode, iterations).items():
        got = result.log_messages[key]
        np.testing.assert_allclose(np.exp(got - got.max()), np.exp(want), atol=1e-12)


def test_views_leaving_in_any_order_equal_separate_runs_to_the_bit():
    # Stacked path: every product is a vector-matrix product of the same sizes as in a separate
    # run, so each network equals its run alone whichever networks are still iterating — here
    # network 2 first (networks 0, 1 and 3 remain: not a slice of the stack), then the others.
    rng = np.random.default_rng(17)
    sizes = [4, 9, 7, 12, 5, 8]
    links = [scaled_table(rng.normal(0.0, 1.0, (sizes[i], sizes[j])), np.float32) for i, j in LADDER]
    networks = []
    for strength in (1.2, 1.0, 0.05, 1.5):
        own = [rng.normal(0.0, strength, (sizes[i], sizes[j])) for i, j in LADDER]
        shared = [e % 2 == 0 for e in range(len(LADDER))]  # a temporal link: one table object
        networks.append(PairwiseMarkovNetwork(
            [rng.normal(0.0, 1.0, k) for k in sizes], LADDER, own,
            [link if s else scaled_table(t, np.float32) for link, s, t in zip(links, shared, own, strict=True)]))
    together = belief_propagation_many(networks, tolerance=1e-7, max_iterations=100, record=[1, 4])
    counts = [r.iterations for r in together]
    assert counts[2] < min(counts[0], counts[1], counts[3]) and len(set(counts)) > 2
    for net, joint in zip(networks, together, strict=True):
        alone = belief_propagation(net, schedule="sequential", tolerance=1e-7, max_iterations=100,
                                   record=[1, 4])
        assert_same_run(alone, joint, (1, 4))


def test_padded_tables_are_the_tables_in_a_corner_of_zeros_made_once_per_width():
    table = scaled_table(np.random.default_rng(2).normal(0.0, 1.0, (3, 5)), np.float32)
    forward, backward = table.padded_tables(7)
    assert forward.shape == backward.shape == (7, 7) and forward.dtype == np.float32
    np.testing.assert_array_equal(forward[:3, :5], table.forward)
    np.testing.assert_array_equal(backward[:5, :3], table.backward)
    assert not forward[3:].any() and not forward[:, 5:].any() and not backward[:, 3:].any()
    forward_shift, backward_shift = table.padded_shifts(7)
    np.testing.assert_array_equal(forward_shift, np.r_[table.forward_shift, np.zeros(4)])
    np.testing.assert_array_equal(backward_shift, np.r_[table.backward_shift, np.zeros(2)])
    assert table.padded_tables(7)[0] is forward and table.padded_tables(8)[0].shape == (8, 8)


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


def test_tabulated_logistics_equal_the_logistic_of_each_count_to_the_bit():
    rng = np.random.default_rng(13)
    params, unit = model.EvidenceParams(), 27.3
    counts = rng.integers(0, 900, (40, 300))
    inside = rng.integers(0, 300, counts.shape)
    with_flanks = inside + rng.integers(0, 500, counts.shape)

    def energy(c):
        return model._log_likelihood(c, unit, params)

    def foreground(twice):
        return model._foreground_log_likelihood(twice / 2.0, unit, params)

    direct = energy(counts)
    tabulated = model._tabulated(energy, counts)
    assert tabulated.view(np.int64).tolist() == direct.view(np.int64).tolist()
    contrast = model._foreground_log_likelihood(band_contrast(inside, with_flanks), unit, params)
    tabulated = model._tabulated(foreground, 3 * inside - with_flanks)
    assert tabulated.view(np.int64).tolist() == contrast.view(np.int64).tolist()
    # Keys spread wider than they are many, and none at all: evaluated as they are.
    for keys in (np.array([0, 10**6]), np.zeros((0, 5), dtype=np.int64)):
        np.testing.assert_array_equal(model._tabulated(energy, keys), energy(keys))


def two_frames_of_random_candidates(
    rng: np.random.Generator, sizes: list[int], low: list[float], high: list[float]
) -> list[FrameEvidence]:
    """Two frames of one pose whose state joints' candidates are ``sizes`` random points each,
    uniform in the box ``low``–``high``."""
    pose = arm_pose({"l": 0.5, "r": 0.6}, {"l": 1.0, "r": 1.2})
    evidences = []
    for frame in (0, 1):
        obs = observation(pose, frame=frame)
        obs.candidates = {name: rng.uniform(low, high, (size, 2))
                          for name, size in zip(obs.candidates, sizes, strict=True)}
        evidences.append(frame_evidence(obs, model.EvidenceParams()))
    return evidences


def test_temporal_links_equal_the_squared_differences_summed_by_einsum_to_the_bit():
    rng = np.random.default_rng(14)
    sizes = rng.integers(5, 60, 4).tolist()
    before, after = two_frames_of_random_candidates(rng, sizes, [0, 0], [320, 240])
    sigma = 0.25 * (before.person.unit + after.person.unit) / 2.0
    for name, link in zip(model.STATE_JOINTS, temporal_links(before, after, 0.25), strict=True):
        points = before.observation.candidates[name], after.observation.candidates[name]
        delta = points[0][:, None] - points[1][None]
        expected = -np.einsum("abk,abk->ab", delta, delta) / (2.0 * sigma**2)
        assert link.view(np.int64).tolist() == expected.view(np.int64).tolist()


def test_frame_evidence_equals_its_formulas_counted_limb_by_limb():
    # The tabulated logistics, the shared lower arms and the wrists' gaps against Eq. (5) of
    # each limb's own counts and np.linalg.norm.
    rng = np.random.default_rng(15)
    pose = arm_pose({"l": 0.4, "r": 0.7}, {"l": 1.1, "r": 0.9})
    obs = observation(pose)
    foreground = (rng.random((240, 320)) < 0.3).astype(np.uint8)
    obs.foreground = MotionPixelSums.from_mask(foreground)
    params = model.EvidenceParams()
    evidence = frame_evidence(obs, params)
    unit, width = obs.person.unit, params.limb_width * obs.person.unit
    for side in "lr":
        elbows, wrists = obs.candidates[f"elbow_{side}"], obs.candidates[f"wrist_{side}"]
        energy, inside, flanks = limb_counts(
            [(obs.energy, width), (obs.foreground, width), (obs.foreground, 3.0 * width)],
            [Limb(elbows, wrists, params.max_lower_arm * unit)],
        )[0]
        expected = (model._log_likelihood(energy, unit, params)
                    + model._foreground_log_likelihood(band_contrast(inside, flanks), unit, params))
        assert evidence.log_lower[side].view(np.int64).tolist() == expected.view(np.int64).tolist()
    wrists = obs.candidates["wrist_l"], obs.candidates["wrist_r"]
    gap = np.linalg.norm(wrists[0][:, None] - wrists[1][None], axis=2)
    expected = np.where(gap < model.HAND_SPAN * unit, -params.wrist_separation, 0.0)
    np.testing.assert_array_equal(evidence.log_wrist_pair, expected)
    assert evidence.wrists_can_meet


def test_network_tables_are_c_ordered_as_the_plain_computations_make_them():
    # BP sums in memory order: a table made faster in another layout would move the beliefs in
    # their last bits.
    rng = np.random.default_rng(16)
    evidences = two_frames_of_random_candidates(rng, [30, 35, 40, 45], [60, 20], [260, 180])
    terms, lower = model.frame_factors(evidences[0], ArmPriors.uniform("front"))
    tables = [*lower, evidences[0].log_wrist_pair, *temporal_links(*evidences, 0.25)]
    assert all(table.ndim == 2 and table.flags.c_contiguous for table in tables)
