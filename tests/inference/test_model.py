"""The arm Markov network: Eq. (8) assembled right, exact on a frame, temporal help, view choice."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

from plugins.inference.bp import belief_propagation
from plugins.inference.limb_evidence import limb_pixel_counts_brute_force, log_limb_likelihood
from plugins.inference.model import (
    STATE_JOINTS,
    EvidenceParams,
    FrameObservation,
    arm_network,
    frame_evidence,
    frame_factors,
    infer_arms,
    refine_elbows,
    refinement_offsets,
)
from plugins.inference.priors import ArmPriors
from tests.inference.synthetic import (
    PERSON,
    SHOULDERS,
    UPPER,
    arm_pose,
    draw_energy,
    grid_candidates,
    observation,
    random_pose,
    truth_priors,
)


@pytest.fixture(scope="module")
def priors():
    rng = np.random.default_rng(0)
    return truth_priors([random_pose(rng) for _ in range(3000)])


def eq8_log_posterior(obs: FrameObservation, priors, params: EvidenceParams, states) -> float:
    """Eq. (8) × Eq. (7) of one configuration, computed directly from its definition."""
    unit = PERSON.unit
    total = 0.0
    for side in "lr":
        s = obs.shoulders[side][0]
        e = obs.candidates[f"elbow_{side}"][states[f"elbow_{side}"]]
        w = obs.candidates[f"wrist_{side}"][states[f"wrist_{side}"]]
        mask = draw_energy_mask(obs)
        for a, b, longest in ((s, e, params.max_upper_arm), (e, w, params.max_lower_arm)):
            width = params.limb_width * unit
            count = limb_pixel_counts_brute_force(mask, a[None], b[None], width, longest * unit)[0, 0]
            if b is e and params.upper_arm_evidence == "fill":
                fill = count / (max(float(np.linalg.norm(e - s)), 1.0) * width)
                total += float(log_limb_likelihood(np.array([fill]), params.fill_scale,
                                                   params.fill_offset)[0])
            else:
                total += float(log_limb_likelihood(np.array([count / unit**2]), params.logistic_scale,
                                                   params.logistic_offset)[0])
        g = priors.grid.index(PERSON.normalise(np.array([s, e, w])))
        upper = priors.tables[(f"shoulder_{side}", f"elbow_{side}")]
        lower = priors.tables[(f"elbow_{side}", f"wrist_{side}")]
        marginal_e = (upper.sum(axis=0)[g[1]] + lower.sum(axis=1)[g[1]]) / 2.0
        total += np.log(upper[g[0], g[1]]) + np.log(lower[g[1], g[2]]) - np.log(marginal_e)
    return total


def draw_energy_mask(obs: FrameObservation) -> np.ndarray:
    rows = obs.energy.rows
    return np.diff(rows, axis=1).astype(np.uint8)


@pytest.mark.parametrize("upper_arm_evidence", ["count", "fill"])
def test_single_frame_network_is_eq_8_and_bp_is_exact(priors, upper_arm_evidence):
    rng = np.random.default_rng(1)
    pose = random_pose(rng)
    # Three candidates per joint: the truth and two others, so every configuration can be listed.
    candidates = {
        name: np.vstack([pose[name], pose[name] + rng.normal(0, 15, (2, 2))]) for name in STATE_JOINTS
    }
    obs = FrameObservation(0, candidates, {s: SHOULDERS[s][None] for s in "lr"},
                           observation(pose).energy)
    params = EvidenceParams(upper_arm_evidence=upper_arm_evidence)
    evidence = frame_evidence(obs, params)
    network = arm_network([evidence], priors)
    assert network.is_forest()
    scores = {}
    for combo in itertools.product(range(3), repeat=4):
        states = dict(zip(STATE_JOINTS, combo, strict=True))
        scores[combo] = eq8_log_posterior(obs, priors, params, states)
        assert network.log_score(combo) == pytest.approx(scores[combo], abs=1e-9)
    best = max(scores, key=scores.get)
    estimate = infer_arms([evidence], {"front": priors}, inference="map")
    assert tuple(estimate.chosen[name] for name in STATE_JOINTS) == best
    # Sum-product beliefs are the exact marginals of the Eq. (8) posterior.
    values = np.array(list(scores.values()))
    weights = np.exp(values - values.max())
    weights /= weights.sum()
    result = belief_propagation(network, schedule="tree")
    for k in range(4):
        marginal = np.zeros(3)
        for combo, weight in zip(scores, weights, strict=True):
            marginal[combo[k]] += weight
        np.testing.assert_allclose(result.beliefs[k], marginal, atol=1e-9)


def test_single_frame_finds_the_arms_on_a_uniform_grid(priors):
    rng = np.random.default_rng(2)
    correct = 0
    trials = 6
    for _ in range(trials):
        pose = random_pose(rng)
        estimate = infer_arms([frame_evidence(observation(pose), EvidenceParams())], {"front": priors})
        errors = [np.linalg.norm(estimate.joints[j] - pose[j]) for j in STATE_JOINTS]
        correct += max(errors) < 0.5 * UPPER
        assert set(estimate.joints) == {*STATE_JOINTS, "shoulder_l", "shoulder_r"}
    assert correct >= 0.75 * trials


def test_multi_frame_recovers_a_frame_whose_evidence_misleads(priors):
    rng = np.random.default_rng(3)
    base = random_pose(rng)
    base = {k: v.copy() for k, v in base.items()}
    poses = []
    for t in range(7):
        pose = {k: v.copy() for k, v in base.items()}
        pose["wrist_l"] = pose["wrist_l"] + np.array([t - 3.0, 0.0])
        poses.append(pose)
    centre = poses[3]
    # The centre frame sees no motion on the left forearm but a strong decoy elsewhere.
    mask = draw_energy(centre)
    elbow = centre["elbow_l"]
    decoy = elbow + (elbow - centre["wrist_l"]) * np.array([-1.0, 1.0])
    cv2.line(mask, tuple(int(v) for v in elbow), tuple(int(v) for v in centre["wrist_l"]), 0, 9)
    cv2.line(mask, tuple(int(v) for v in elbow), tuple(int(v) for v in decoy), 1, 13)
    params = EvidenceParams()
    evidences = [
        frame_evidence(observation(p, frame=t, mask=mask if t == 3 else None), params)
        for t, p in enumerate(poses)
    ]
    single = infer_arms([evidences[3]], {"front": priors})
    multi = infer_arms(evidences, {"front": priors}, output_index=3, temporal_sigma=0.25)
    assert np.linalg.norm(single.joints["wrist_l"] - centre["wrist_l"]) > 0.5 * UPPER
    assert np.linalg.norm(multi.joints["wrist_l"] - centre["wrist_l"]) < 0.5 * UPPER
    assert multi.converged and multi.iterations <= 10
    flooding = infer_arms(evidences, {"front": priors}, output_index=3, schedule="flooding")
    np.testing.assert_allclose(flooding.joints["wrist_l"], multi.joints["wrist_l"])
    assert multi.history["wrist_l"].shape == (multi.iterations + 1, len(grid_candidates()))


def test_view_with_the_better_prior_wins():
    rng = np.random.default_rng(4)
    arms_down = truth_priors([random_pose(rng, 0.35, 0.65) for _ in range(2000)], view="front")
    arms_up = truth_priors([random_pose(rng, -0.45, -0.15) for _ in range(2000)], view="left")
    pose = random_pose(rng, -0.35, -0.25)
    evidence = frame_evidence(observation(pose), EvidenceParams())
    estimate = infer_arms([evidence], {"front": arms_down, "left": arms_up})
    assert estimate.view == "left"
    assert estimate.view_scores["left"] > estimate.view_scores["front"]


def test_shoulders_are_refined_among_girdle_candidates(priors):
    rng = np.random.default_rng(5)
    pose = random_pose(rng)
    obs = observation(pose)
    # A wrong girdle candidate first (it fixes the person frame), the true one second.
    obs.shoulders = {s: np.vstack([SHOULDERS[s] + [0.0, 25.0], SHOULDERS[s]]) for s in "lr"}
    estimate = infer_arms([frame_evidence(obs, EvidenceParams())], {"front": priors})
    for side in "lr":
        if np.linalg.norm(estimate.joints[f"elbow_{side}"] - pose[f"elbow_{side}"]) < 10:
            np.testing.assert_allclose(estimate.joints[f"shoulder_{side}"], SHOULDERS[side])


def test_a_refined_elbow_is_eq_8s_best_point_near_the_chosen_candidate(priors):
    rng = np.random.default_rng(7)
    pose = random_pose(rng)
    params = EvidenceParams()
    evidence = frame_evidence(observation(pose), params)
    chosen = infer_arms([evidence], {"front": priors}, elbow_refine_radius=0.0)
    refined = infer_arms([evidence], {"front": priors}, elbow_refine_radius=0.25)
    offsets = refinement_offsets(0.25 * PERSON.unit)
    assert refined.chosen == chosen.chosen  # the beliefs and states stay the candidates'
    for side in "lr":
        elbow, wrist = f"elbow_{side}", f"wrist_{side}"
        # Eq. (8) from its definition with this side's elbow at each lattice point and every
        # other joint where inference put it.
        fixed = {name: chosen.joints[name][None] for name in STATE_JOINTS}
        lattice = chosen.joints[elbow] + offsets
        obs = FrameObservation(0, {**fixed, elbow: lattice}, evidence.observation.shoulders,
                               evidence.observation.energy)
        scores = [eq8_log_posterior(obs, priors, params, {**dict.fromkeys(STATE_JOINTS, 0), elbow: k})
                  for k in range(len(lattice))]
        np.testing.assert_allclose(refined.joints[elbow], lattice[int(np.argmax(scores))])
        assert refined.joints[wrist].tolist() == chosen.joints[wrist].tolist()
    assert any(not np.array_equal(refined.joints[f"elbow_{s}"], chosen.joints[f"elbow_{s}"]) for s in "lr")


def test_a_refined_elbow_follows_a_tight_temporal_link_to_the_next_frame(priors):
    pose = random_pose(np.random.default_rng(7))
    evidence = frame_evidence(observation(pose), EvidenceParams())
    joints = infer_arms([evidence], {"front": priors}, elbow_refine_radius=0.0).joints
    # The next frame's elbows just past the lattice's edge: with a σ far below the lattice step
    # the link outweighs everything else, so each elbow goes to the lattice point nearest them.
    reach = 0.25 * PERSON.unit
    nearby = {name: joints[name] + (np.array([reach + 1.0, 0.0]) if name.startswith("elbow") else 0.0)
              for name in joints}
    refined = refine_elbows(evidence, joints, priors, 0.25, [(evidence, nearby)], temporal_sigma=0.01)
    for side in "lr":
        np.testing.assert_allclose(refined[side], joints[f"elbow_{side}"] + [reach, 0.0])


def _two_forearms(pose, decoy_side="l"):
    """The pose's energy plus a second forearm of the same length from the same elbow, mirrored
    about the upper arm: motion cannot tell the true wrist from the decoy's end."""
    elbow, wrist = pose[f"elbow_{decoy_side}"], pose[f"wrist_{decoy_side}"]
    axis = (elbow - pose[f"shoulder_{decoy_side}"]) / np.linalg.norm(elbow - pose[f"shoulder_{decoy_side}"])
    forearm = wrist - elbow
    decoy = elbow + 2 * np.dot(forearm, axis) * axis - forearm
    mask = draw_energy(pose)
    cv2.line(mask, tuple(int(v) for v in np.round(elbow)), tuple(int(v) for v in np.round(decoy)), 1, 9)
    return decoy, mask


@pytest.mark.parametrize("hand", ["true", "decoy"])
def test_a_skin_blob_wrist_beats_a_wrist_found_by_motion_alone(hand):
    pose = arm_pose({"l": 0.3 * np.pi, "r": 0.5 * np.pi}, {"l": 0.0, "r": 0.5 * np.pi})
    decoy, mask = _two_forearms(pose)
    wrists = np.array([pose["wrist_l"], decoy])
    obs = observation(pose, mask=mask)
    obs.candidates = {**obs.candidates, "wrist_l": wrists,
                      "elbow_l": np.array([pose["elbow_l"]]), "elbow_r": np.array([pose["elbow_r"]]),
                      "wrist_r": np.array([pose["wrist_r"]])}
    obs.hands = {"wrist_l": np.array([hand == "true", hand == "decoy"]), "wrist_r": np.array([False])}
    estimate = infer_arms([frame_evidence(obs, EvidenceParams())], {"front": ArmPriors.uniform("front")})
    expected = pose["wrist_l"] if hand == "true" else decoy
    np.testing.assert_allclose(estimate.joints["wrist_l"], expected)
    assert estimate.beliefs["wrist_l"].max() > 0.99  # the log-odds of 10 decide, not a tie


def test_two_wrists_on_one_hand_pay_the_separation_penalty():
    pose = arm_pose({"l": 0.5 * np.pi, "r": 0.5 * np.pi}, {"l": 0.5 * np.pi, "r": 0.5 * np.pi})
    hands = np.array([[160.0, 150.0], [200.0, 150.0]])  # a hand span apart: 1 shoulder width
    obs = observation(pose, mask=np.zeros((240, 320), np.uint8))
    obs.candidates = {**obs.candidates, "wrist_l": hands, "wrist_r": hands}
    params = EvidenceParams(wrist_separation=3.0)
    network = arm_network([frame_evidence(obs, params)], ArmPriors.uniform("front"))
    elbow_l, elbow_r = 0, 0
    same = network.log_score([elbow_l, elbow_r, 0, 0])
    apart = network.log_score([elbow_l, elbow_r, 0, 1])
    assert apart - same == pytest.approx(3.0)
    # Apart, the two wrists do not interact: no edge is added.
    obs.candidates = {**obs.candidates, "wrist_l": hands[:1], "wrist_r": hands[1:]}
    assert len(arm_network([frame_evidence(obs, params)], ArmPriors.uniform("front")).edges) == 2


@pytest.mark.parametrize("upright_score, expected", [(1.0, 0), (1e-3, 1)])
def test_a_girdle_hypothesis_prior_holds_the_shoulder_when_the_arm_gives_no_evidence(
    upright_score, expected
):
    pose = arm_pose({"l": 0.5 * np.pi, "r": 0.5 * np.pi}, {"l": 0.5 * np.pi, "r": 0.5 * np.pi})
    obs = observation(pose, mask=np.zeros((240, 320), np.uint8))
    obs.shoulders = {s: np.vstack([SHOULDERS[s], SHOULDERS[s] + [0.0, 6.0]]) for s in "lr"}
    obs.shoulder_scores = {s: np.array([upright_score, 0.5]) for s in "lr"}
    estimate = infer_arms([frame_evidence(obs, EvidenceParams())], {"front": ArmPriors.uniform("front")})
    for side in "lr":
        np.testing.assert_allclose(estimate.joints[f"shoulder_{side}"], obs.shoulders[side][expected])


def test_priors_looked_up_at_a_frames_cells_equal_those_at_its_positions(priors):
    # The frame's grid cells are found once for every view, and the log tables taken once: the
    # terms must equal, to the bit, looking each view's priors up at the normalised positions.
    rng = np.random.default_rng(5)
    obs = observation(random_pose(rng), candidates=rng.uniform([0, 0], [320, 240], (40, 2)))
    obs.shoulders = {side: np.concatenate([obs.shoulders[side], rng.normal(obs.shoulders[side], 6.0, (4, 2))])
                     for side in "lr"}
    evidence = frame_evidence(obs, EvidenceParams())
    other = truth_priors([random_pose(rng) for _ in range(500)], view="left")
    for view_priors in (priors, other):
        terms, lower = frame_factors(evidence, view_priors)
        person = obs.person
        for k, side in enumerate("lr"):
            shoulder, elbow, wrist = f"shoulder_{side}", f"elbow_{side}", f"wrist_{side}"
            elbows, wrists = person.normalise(obs.candidates[elbow]), person.normalise(obs.candidates[wrist])
            upper = view_priors.log_pair((shoulder, elbow), person.normalise(obs.shoulders[side][:1]), elbows)[0]
            expected = evidence.log_upper[side] + upper - view_priors.log_marginal(elbow, elbows)
            np.testing.assert_array_equal(terms[STATE_JOINTS.index(elbow)], expected)
            table = view_priors.tables[(elbow, wrist)]
            looked_up = np.log(table[view_priors.grid.index(elbows)[:, None], view_priors.grid.index(wrists)[None]])
            np.testing.assert_array_equal(lower[k], evidence.log_lower[side] + looked_up)
        shoulders = evidence.grid_cells(view_priors.grid)["shoulder_l"]
        np.testing.assert_array_equal(shoulders, view_priors.grid.index(person.normalise(obs.shoulders["l"])))
