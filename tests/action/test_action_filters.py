"""The temporal action filters: isolated flips are cleaned, true changes kept with bounded lag."""

from __future__ import annotations

import numpy as np
import pytest

from plugins.action.hmm import (
    ActionHMM,
    ActionHMMWindow,
    forward_backward,
    forward_filter,
    label_emissions,
    sticky_transition_matrix,
    viterbi,
)
from plugins.action.vote import ActionVote, sliding_majority_vote
from plugins.messages import Action, PersonAction
from workbench import Context

WALK, RUN, STAND = 0, 1, 2


def noisy_change_sequence() -> tuple[np.ndarray, np.ndarray]:
    """40 frames of walk then 40 of run, with isolated one- and two-frame flips: (noisy, truth)."""
    truth = np.array([WALK] * 40 + [RUN] * 40)
    noisy = truth.copy()
    noisy[[5, 13, 22, 23, 31]] = [RUN, STAND, RUN, RUN, STAND]
    noisy[[47, 58, 59, 66, 74]] = [WALK, STAND, STAND, WALK, STAND]
    return noisy, truth


def first_index_of(labels: np.ndarray, label: int, start: int) -> int:
    return start + int(np.argmax(labels[start:] == label))


def test_transition_matrix_is_sticky_and_stochastic():
    a = sticky_transition_matrix(4, 0.9)
    np.testing.assert_allclose(a.sum(axis=1), 1.0)
    np.testing.assert_allclose(np.diag(a), 0.9)
    np.testing.assert_allclose(a[0, 1:], 0.1 / 3)
    assert sticky_transition_matrix(1, 0.5).tolist() == [[1.0]]


def test_emissions_follow_the_confusion_model_and_score():
    e = label_emissions(np.array([1, 1, -1]), np.array([1.0, 0.0, 0.7]), 4, 0.8)
    np.testing.assert_allclose(e[0], [0.2 / 3, 0.8, 0.2 / 3, 0.2 / 3])
    np.testing.assert_allclose(e[1], 0.25)  # a score of 0 says nothing
    np.testing.assert_allclose(e[2], 1.0)  # no observation


def test_forward_filter_matches_brute_force_enumeration():
    rng = np.random.default_rng(3)
    a = sticky_transition_matrix(3, 0.7)
    e = rng.uniform(0.1, 1.0, size=(4, 3))
    # Brute force P(s_t | o_1..o_t) for t = 3 by summing over all 3^4 paths.
    joint = np.zeros(3)
    for path in np.ndindex(3, 3, 3, 3):
        p = 1.0 / 3 * e[0, path[0]]
        for t in range(1, 4):
            p *= a[path[t - 1], path[t]] * e[t, path[t]]
        joint[path[3]] += p
    np.testing.assert_allclose(forward_filter(e, a)[3], joint / joint.sum())


def test_forward_backward_and_viterbi_match_brute_force():
    rng = np.random.default_rng(5)
    a = sticky_transition_matrix(3, 0.6)
    e = rng.uniform(0.05, 1.0, size=(5, 3))
    marginal = np.zeros((5, 3))
    best, best_path = -1.0, None
    for path in np.ndindex(*(3,) * 5):
        p = 1.0 / 3 * e[0, path[0]]
        for t in range(1, 5):
            p *= a[path[t - 1], path[t]] * e[t, path[t]]
        marginal[np.arange(5), path] += p
        if p > best:
            best, best_path = p, path
    np.testing.assert_allclose(
        forward_backward(e, a), marginal / marginal.sum(axis=1, keepdims=True)
    )
    assert viterbi(e, a).tolist() == list(best_path)


def test_viterbi_cleans_flips_and_keeps_the_change():
    noisy, truth = noisy_change_sequence()
    e = label_emissions(noisy, np.ones(len(noisy)), 3, 0.8)
    path = viterbi(e, sticky_transition_matrix(3, 0.95))
    assert (path == truth).mean() >= 0.97
    assert abs(first_index_of(path, RUN, 30) - 40) <= 1


def test_online_filter_cleans_flips_with_bounded_lag():
    noisy, truth = noisy_change_sequence()
    e = label_emissions(noisy, np.ones(len(noisy)), 3, 0.8)
    decoded = forward_filter(e, sticky_transition_matrix(3, 0.99)).argmax(axis=1)
    assert (decoded[:40] == WALK).all()  # no flip of one or two frames survives
    switch = first_index_of(decoded, RUN, 35)
    assert 40 <= switch <= 43  # causal: the change shows after three frames of evidence
    assert (decoded[switch:] == RUN).all()


@pytest.mark.parametrize("align, max_lag", [("centre", 0), ("trailing", 4)])
def test_majority_vote_cleans_flips_and_keeps_the_change(align, max_lag):
    noisy, truth = noisy_change_sequence()
    voted, share = sliding_majority_vote(noisy, 7, align)
    switch = first_index_of(voted, RUN, 30)
    assert 40 <= switch <= 40 + max_lag
    assert (voted[:40] == WALK).all()
    assert (voted[switch:] == RUN).all()
    assert ((share > 0.5) & (share <= 1.0)).all()


def test_majority_vote_ties_missing_frames_and_weights():
    assert sliding_majority_vote(np.array([0, 1]), 2, "trailing")[0].tolist() == [0, 1]
    labels, share = sliding_majority_vote(np.array([-1, -1, 2, -1]), 3)
    assert labels.tolist() == [-1, 2, 2, 2]
    np.testing.assert_allclose(share, [0, 1, 1, 1])
    weighted = sliding_majority_vote(np.array([0, 1, 1]), 3, weights=np.array([0.9, 0.2, 0.2]))[0]
    assert weighted[1] == 0


def actions(labels: list[str], person_id: int = 7) -> list[Action]:
    return [
        Action(frame=t, people=[PersonAction(id=person_id, label=label, score=0.9)])
        for t, label in enumerate(labels)
    ]


def test_vote_node_filters_per_person_in_its_window():
    node = ActionVote(ActionVote.Params(size=5), Context(node_id="vote"))
    stream = actions(["walk", "walk", "run", "walk", "walk", "walk"] + ["run"] * 4)
    before, after = node.window().before, node.window().after
    out = [
        node.process(t, action=stream[max(0, t - before) : t + after + 1])["action"]
        for t in range(len(stream))
    ]
    labels = [message.people[0].label for message in out]
    assert labels == ["walk"] * 6 + ["run"] * 4
    assert all(message.people[0].id == 7 for message in out)


def test_vote_node_outvotes_unsure_labels_with_sure_ones():
    # A ragdoll's first frames of a far runner read `walk` while its speed is unsure (low score);
    # by default the vote weighs each label by its score, so the sure `run` after them wins.
    node = ActionVote(ActionVote.Params(), Context(node_id="vote"))
    stream = [
        Action(frame=t, people=[PersonAction(id=0, label=label, score=score)])
        for t, (label, score) in enumerate([("walk", 0.2)] * 5 + [("run", 0.9)] * 10)
    ]
    after = node.window().after
    labels = [node.process(t, action=stream[: t + after + 1])["action"].people[0].label for t in range(5)]
    assert labels == ["run"] * 5
    unweighted = ActionVote(ActionVote.Params(weight_by_score=False), Context(node_id="vote"))
    assert unweighted.process(1, action=stream[:9])["action"].people[0].label == "walk"


def test_hmm_nodes_keep_people_apart_and_learn_new_labels():
    online = ActionHMM(ActionHMM.Params(labels=["walk"]), Context(node_id="hmm"))
    a = actions(["walk"] * 10 + ["run"] + ["walk"] * 5, person_id=0)
    b = actions(["jump"] * 16, person_id=1)
    results = [
        online.process(t, action=Action(frame=t, people=a[t].people + b[t].people))["action"]
        for t in range(16)
    ]
    assert [r.people[0].label for r in results] == ["walk"] * 16
    assert [r.people[1].label for r in results] == ["jump"] * 16
    assert results[-1].people[0].score > 0.9

    window = ActionHMMWindow(ActionHMMWindow.Params(size=9), Context(node_id="hmmw"))
    stream = actions(["walk"] * 6 + ["run"] + ["walk"] * 6)
    out = window.process(6, action=stream[2:11])["action"]
    assert out.people[0].label == "walk" and out.people[0].id == 7
