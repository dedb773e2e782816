from __future__ import annotations

import numpy as np
import pytest

from plugins.ragdoll.body import stature
from plugins.ragdoll.database import (
    Clip,
    DatabaseConfig,
    MotionDatabase,
    NearestScan,
    database_key,
    library_clips,
    resample_joints,
)
from plugins.ragdoll.descriptor import pose_descriptor, temporal_descriptor
from tests.ragdoll.helpers import synthetic_clip


def _clips() -> list[Clip]:
    return [
        Clip("stride", synthetic_clip("stride", 120), 1 / 60, "walk"),
        Clip("reach", synthetic_clip("reach", 120), 1 / 60, "wave"),
    ]


def test_resample_keeps_end_points_and_interpolates():
    j = np.arange(5.0)[:, None, None] * np.ones((5, 15, 3))
    r = resample_joints(j, 0.1, 20.0)
    np.testing.assert_allclose(r[:, 0, 0], np.arange(9) * 0.5)


def test_held_out_frames_get_their_clips_label():
    db = MotionDatabase.build(_clips(), DatabaseConfig(fps=30.0))
    assert db.actions == ["walk", "wave"]
    assert len(db) == 2 * 2 * 60  # two clips at 30 fps, and their mirror images
    for clip in _clips():
        held_out = clip.joints[1::2]  # the 60 fps frames the 30 fps database skipped
        labels = [m.label for m in db.query(pose_descriptor(held_out))]
        assert labels == [clip.action] * len(held_out)


def test_library_held_out_frames_get_their_clips_label():
    clips = library_clips(["walk", "run", "jump", "stand"])
    db = MotionDatabase.build(clips, DatabaseConfig(fps=30.0))
    for clip in clips:
        held_out = clip.joints[1::2]
        labels = np.array([m.label for m in db.query(pose_descriptor(held_out))])
        assert np.mean(labels == clip.action) >= 0.9, clip.name


def test_library_restricted_to_the_papers_actions():
    clips = library_clips(actions=["stand", "walk", "run"])
    assert sorted({c.action for c in clips}) == ["run", "stand", "walk"]
    with pytest.raises(ValueError, match="no motion-capture clip"):
        library_clips(actions=["walk_run"])


def test_prediction_is_the_next_frame_and_votes_count():
    db = MotionDatabase.build(_clips()[:1], DatabaseConfig(fps=30.0, mirror=False))
    match = db.query(db.descriptors[10])[0]
    assert (match.index, match.distance, match.score) == (10, 0.0, 1.0)
    assert db.frame_of[match.index] == 10
    np.testing.assert_allclose(db.next_poses[10], db.next_poses[11 - 1])
    three = db.query(db.descriptors[10], k=3)[0]
    assert three.label == "walk" and three.score == 1.0


def test_temporal_database_separates_a_pose_reached_from_opposite_directions():
    # In the stride clip every pose is passed twice per cycle (legs opening and closing); only
    # the previous frames tell the two apart.
    clip = _clips()[0]
    single = MotionDatabase.build([clip], DatabaseConfig(fps=30.0, mirror=False))
    stacked = MotionDatabase.build([clip], DatabaseConfig(fps=30.0, history=3, mirror=False))
    frames = resample_joints(clip.joints, clip.frame_time, 30.0)
    query = temporal_descriptor(pose_descriptor(frames), 3, "stack")
    found = np.array([m.index for m in stacked.query(query)])
    np.testing.assert_array_equal(found[3:], np.arange(3, len(frames)))
    single_found = np.array([m.index for m in single.query(pose_descriptor(frames))])
    assert single_found.shape == found.shape


def test_cache_is_reused_and_keyed_by_content(tmp_path):
    clips = _clips()
    config = DatabaseConfig(fps=30.0)
    first = MotionDatabase.cached(clips, config, str(tmp_path))
    files = list(tmp_path.glob("motion-db-*.npz"))
    assert len(files) == 1
    again = MotionDatabase.cached(clips, config, str(tmp_path))
    np.testing.assert_array_equal(again.descriptors, first.descriptors)
    assert again.labels.tolist() == first.labels.tolist()
    changed = [Clip(c.name, c.joints * 1.01, c.frame_time, c.action) for c in clips]
    assert database_key(changed, config) != database_key(clips, config)
    assert database_key(clips, DatabaseConfig(fps=25.0)) != database_key(clips, config)


def test_speed_tells_apart_clips_of_the_same_poses():
    stride = synthetic_clip("stride", 60)
    forward = np.arange(60)[:, None, None] * np.array([0.0, 0.0, 1.0])  # metres per frame
    clips = [
        Clip("slow", stride + 0.02 * forward, 1 / 30, "walk"),
        Clip("fast", stride + 0.08 * forward, 1 / 30, "run"),
    ]
    db = MotionDatabase.build(clips, DatabaseConfig(fps=30.0))
    np.testing.assert_allclose(db.speeds[db.labels == "walk"], 0.6 / stature(stride[0]), rtol=1e-6)
    poses = pose_descriptor(stride[5:50:5])
    for label, speed in (("walk", 0.3), ("run", 1.5)):
        matches = db.query(poses, speeds=np.full(len(poses), speed))
        assert {m.label for m in matches} == {label}


def test_the_scan_finds_the_trees_nearest_rows():
    # The library has identical rows (its standing capture repeats one pose): of those the scan
    # must answer the one the tree answers.
    db = MotionDatabase.build(library_clips(["walk", "run", "stand"]), DatabaseConfig(fps=30.0))
    rng = np.random.default_rng(2)
    for tree in (db.tree, db.motion_tree):
        scan = NearestScan(tree)
        rows = tree.data[rng.choice(len(tree.data), 40, replace=False)]
        stand = tree.data[db.labels == "stand"][:3]
        for queries in (rows, stand, rows + 0.05 * rng.normal(size=rows.shape), rng.normal(size=rows.shape)):
            # Each alone, all at once, and one point at several values of its last coordinate.
            speeds = np.column_stack([np.repeat(queries[:1, :-1], 8, axis=0), np.linspace(0.0, 6.0, 8)])
            for batch in (*queries[:5, None], queries, speeds):
                distances, indices = tree.query(batch, k=1)
                found, found_distances = scan.nearest(batch)
                np.testing.assert_array_equal(found, indices)
                np.testing.assert_allclose(found_distances, distances, rtol=1e-12, atol=1e-12)


def test_a_frames_queries_and_bulk_ones_get_the_same_matches():
    db = MotionDatabase.build(library_clips(["walk", "run", "stand"]), DatabaseConfig(fps=30.0))
    poses = pose_descriptor(library_clips(["jump"])[0].joints)
    speeds = np.linspace(0.0, 3.0, len(poses))
    bulk = db.query(poses, speeds=speeds)
    assert len(poses) > 64  # the tree's side of MotionDatabase.query
    few = [m for p, s in zip(poses, speeds, strict=True) for m in db.query(p, speeds=np.array([s]))]
    assert [(m.label, m.index) for m in few] == [(m.label, m.index) for m in bulk]
    np.testing.assert_allclose([m.distance for m in few], [m.distance for m in bulk], rtol=1e-12)
