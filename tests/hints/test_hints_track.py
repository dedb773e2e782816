"""Tracking by detection: IoU, gated Hungarian assignment, birth, death and coasting."""

from __future__ import annotations

import numpy as np

from plugins.hints.track import BoxTracker, Track, TrackHints, assign, association_cost, box_iou
from plugins.messages import BodyPart, BodyPartHints, PersonHints
from workbench import Context


def test_box_iou_known_values():
    a = np.array([[0, 0, 10, 10], [0, 0, 4, 4]])
    b = np.array([[5, 0, 10, 10], [0, 0, 10, 10], [20, 20, 2, 2]])
    np.testing.assert_allclose(box_iou(a, b), [[50 / 150, 1.0, 0.0], [0.0, 16 / 100, 0.0]])
    assert box_iou(np.zeros((0, 4)), b).shape == (0, 3)


def test_association_cost_is_scale_free_and_gated():
    track = np.array([[0, 0, 10, 20]])
    near, far = [3, 0, 10, 20], [50, 0, 10, 20]
    cost, feasible = association_cost(track, np.array([near, far]), max_distance=1.0)
    assert feasible.tolist() == [[True, False]]
    np.testing.assert_allclose(cost[0, 0], (1 - 140 / 260) + 3 / 20)
    scaled, _ = association_cost(track * 3, np.array([near]) * 3, max_distance=1.0)
    np.testing.assert_allclose(scaled, cost[:, :1])


def test_assign_finds_the_global_optimum_not_the_greedy_one():
    # Greedy would take (0, 0) at cost 1 and then pay 10 for (1, 1); the optimum pays 2 + 2.
    cost = np.array([[1.0, 2.0], [2.0, 10.0]])
    matches, rows, cols = assign(cost, np.ones_like(cost, dtype=bool))
    assert sorted(map(tuple, matches.tolist())) == [(0, 1), (1, 0)]
    assert rows.size == 0 and cols.size == 0


def test_assign_never_matches_across_the_gate():
    cost = np.array([[0.1, 5.0], [0.2, 0.3]])
    feasible = np.array([[True, False], [False, False]])
    matches, rows, cols = assign(cost, feasible)
    assert matches.tolist() == [[0, 0]]
    assert rows.tolist() == [1] and cols.tolist() == [1]
    empty, rows, cols = assign(np.zeros((0, 2)), np.zeros((0, 2), dtype=bool))
    assert empty.shape == (0, 2) and cols.tolist() == [0, 1]


def walkers(t: int) -> np.ndarray:
    """Two people crossing paths: one walks right at 6 px/frame, the other left at 6 px/frame."""
    return np.array([[10 + 6 * t, 50, 20, 60], [190 - 6 * t, 52, 20, 60]], dtype=float)


def test_tracker_births_after_min_hits_and_keeps_ids_through_a_crossing():
    tracker = BoxTracker(min_hits=3, max_misses=5, max_distance=1.0)
    ids = [tracker.update(walkers(t)) for t in range(30)]
    assert ids[0].tolist() == [-1, -1] and ids[1].tolist() == [-1, -1]
    assert ids[2].tolist() == [0, 1]
    # The walkers overlap around t = 15; constant-velocity prediction keeps them apart.
    assert all(frame_ids.tolist() == [0, 1] for frame_ids in ids[2:])


def test_tracker_coasts_through_misses_and_dies_after_max_misses():
    tracker = BoxTracker(min_hits=2, max_misses=3)
    for t in range(5):
        tracker.update(walkers(t)[:1])
    for _ in range(3):  # hidden for three frames: the track coasts on its velocity
        tracker.update(np.zeros((0, 4)))
    assert tracker.update(walkers(8)[:1]).tolist() == [0]
    for _ in range(4):
        tracker.update(np.zeros((0, 4)))
    assert tracker.tracks == []
    assert tracker.update(walkers(13)[:1]).tolist() == [-1]  # a new, unconfirmed track


def test_track_node_relabels_people_with_hypothesis_ids():
    node = TrackHints(TrackHints.Params(min_hits=2), Context(node_id="track"))
    outputs = []
    for t in range(4):
        people = [
            PersonHints(id=k, box=tuple(box), parts=[BodyPart(name="head", x=box[0], y=box[1])])
            for k, box in enumerate(walkers(t)[::-1] if t % 2 else walkers(t))
        ]
        # No box: the tracker uses the extent of the parts.
        parts = [
            BodyPart(name="foot_l", x=150.0 + 6 * t, y=300.0),
            BodyPart(name="head", x=150.0, y=200.0),
        ]
        people.append(PersonHints(id=9, parts=parts))
        outputs.append(node.process(t, hints=BodyPartHints(people=people))["hints"])
    assert outputs[0].people == []
    for out, t in zip(outputs[1:], range(1, 4), strict=True):
        by_id = {person.id: person for person in out.people}
        assert set(by_id) == {0, 1, 2}
        assert by_id[0].parts[0].x == walkers(t)[0, 0]
        assert by_id[1].parts[0].x == walkers(t)[1, 0]
        assert by_id[2].parts[0].name == "foot_l"


def test_association_gate_refuses_a_fragment_of_the_tracked_body():
    track = np.array([[100.0, 100.0, 20.0, 60.0]])
    whole, legs = [101.0, 100.0, 20.0, 60.0], [100.0, 130.0, 20.0, 30.0]
    _, feasible = association_cost(track, np.array([whole, legs]), max_distance=1.0, max_scale=1.5)
    assert feasible.tolist() == [[True, False]]
    _, ungated = association_cost(track, np.array([whole, legs]), max_distance=1.0)
    assert ungated.tolist() == [[True, True]]


def test_a_lost_track_takes_its_id_back_within_reach_and_not_beyond():
    tracker = BoxTracker(min_hits=2, max_misses=60, max_distance=0.5, reach=0.02, coast=2)
    standing = np.array([[100.0, 50.0, 20.0, 60.0]])
    for _ in range(5):
        tracker.update(standing)
    for _ in range(40):  # faded into the background for 40 frames (0.8 s at 50 fps)
        tracker.update(np.zeros((0, 4)))
    # Found again 0.6 box heights away, beyond the one-frame gate (0.5) but within 0.5 + 40 × 0.02.
    assert tracker.update(standing + [36.0, 0.0, 0.0, 0.0]).tolist() == [0]
    for _ in range(5):
        tracker.update(np.zeros((0, 4)))
    # Two box heights away after 5 frames is another person: a new, tentative track.
    assert tracker.update(standing + [156.0, 0.0, 0.0, 0.0]).tolist() == [-1]


def test_a_lost_track_waits_where_it_was_after_coasting():
    tracker = BoxTracker(min_hits=2, max_misses=60, max_distance=0.5, reach=0.0, coast=3)
    for t in range(6):
        tracker.update(walkers(t)[:1])  # 6 px/frame to the right
    for _ in range(30):
        tracker.update(np.zeros((0, 4)))
    # Extrapolated for 3 frames only (18 px), not 30 (180 px): still within the 30 px gate there.
    assert tracker.update(walkers(5)[:1] + [18.0, 0.0, 0.0, 0.0]).tolist() == [0]


def test_confirmed_tracks_choose_before_tentative_ones():
    tracker = BoxTracker(min_hits=3, max_distance=1.0, reach=0.0)
    body = np.array([[100.0, 50.0, 20.0, 60.0]])
    for _ in range(3):
        tracker.update(body)
    # A fragment-born tentative track sits right on the body's next box; the confirmed track,
    # slightly farther, still gets it, and the tentative one dies unmatched.
    tracker.tracks.append(Track(box=body[0] + [6.0, 0.0, 0.0, 0.0], velocity=np.zeros(2), hits=2))
    assert tracker.update(body + [6.0, 0.0, 0.0, 0.0]).tolist() == [0]
    assert len(tracker.tracks) == 1 and tracker.tracks[0].id == 0
