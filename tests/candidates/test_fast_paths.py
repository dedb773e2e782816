"""The vectorised candidate code against the straightforward forms it replaced: same outputs.

Each reference is the former implementation, kept here only as the specification of the fast one.
"""

import cv2
import numpy as np
import pytest

from plugins.candidates.detected import (
    _best_first,
    _first_of_each,
    detected_candidates,
    far_borders,
    rectangle_offsets,
    suppress_near,
    suppress_near_each,
)
from plugins.candidates.girdle import DROPS, LEANS_DEG, SPREADS, girdle_hypotheses, shoulder_girdle
from plugins.candidates.refine import _norms, refine_shoulder, refine_shoulders


def reference_refine(energy, shoulder, elbow, width, radius, samples=24, tie_break=0.05):
    r = int(np.ceil(radius))
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    inside = dx**2 + dy**2 <= radius**2
    offsets = np.stack([dx[inside], dy[inside]], axis=1).astype(np.float32)
    starts = np.asarray(shoulder, np.float32) + offsets
    axis = np.asarray(elbow, np.float32) - starts
    lengths = np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-6)
    normal = np.stack([-axis[:, 1], axis[:, 0]], axis=1) / lengths
    t = np.linspace(0.0, 1.0, samples, dtype=np.float32)[None, :, None, None]
    u = np.linspace(-width / 2, width / 2, max(2, int(round(width))), dtype=np.float32)[None, None, :, None]
    points = (starts[:, None, None] + t * axis[:, None, None] + u * normal[:, None, None]).reshape(len(offsets), -1, 2)
    moving = cv2.remap((energy > 0).astype(np.float32), points[..., 0], points[..., 1], cv2.INTER_NEAREST)
    coverage = moving.mean(axis=1)
    if coverage.max() <= 0:
        return np.asarray(shoulder, np.float64), 0.0
    best = int(np.argmax(coverage - tie_break * np.linalg.norm(offsets, axis=1) / max(radius, 1e-6)))
    return starts[best].astype(np.float64), float(coverage[best])


def reference_suppress(points, scores, radius, limit=None):
    if len(points) == 0:
        return points, scores
    order = np.argsort(-scores, kind="stable")
    points, scores = points[order], scores[order]
    cell = np.floor(points / max(radius / np.sqrt(2.0), 1e-6)).astype(np.int64)
    _, first = np.unique(cell[:, 0] * 1_000_003 + cell[:, 1], return_index=True)
    left, kept = np.sort(first), []
    while len(left) and (limit is None or len(kept) < limit):
        best, left = left[0], left[1:]
        kept.append(int(best))
        d = points[left] - points[best]
        left = left[d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] >= radius * radius]
    return points[kept], scores[kept]


def reference_far_borders(energy, pivots, length, width, n_angles=36, min_fill=0.04, samples_across=5):
    pivots = np.asarray(pivots, np.float32).reshape(-1, 2)
    angles = np.linspace(0.0, 2 * np.pi, n_angles, endpoint=False)
    step = max(1.0, width / samples_across)
    dx, dy, u = rectangle_offsets(angles, length, width, step)
    n_rows, n_across = dx.shape[1], dx.shape[2]
    map_x = (pivots[:, 0, None, None, None] + dx[None]).reshape(len(pivots) * n_angles, -1)
    map_y = (pivots[:, 1, None, None, None] + dy[None]).reshape(len(pivots) * n_angles, -1)
    sampled = cv2.remap((energy > 0).astype(np.uint8), map_x, map_y, cv2.INTER_NEAREST, borderValue=0)
    sampled = sampled.reshape(-1, n_across).astype(np.float32)
    per_row = (sampled @ np.ones(n_across, np.float32)).reshape(-1, n_rows)
    lateral_row = (sampled @ u).reshape(-1, n_rows)
    occupied = per_row > 0
    before, after = np.zeros_like(occupied), np.zeros_like(occupied)
    before[:, 1:], after[:, :-1] = occupied[:, :-1], occupied[:, 1:]
    rect, start = np.nonzero(occupied & ~before)
    _, end = np.nonzero(occupied & ~after)
    pixels, lateral_sum = np.cumsum(per_row, axis=1), np.cumsum(lateral_row, axis=1)
    area = pixels[rect, end] - pixels[rect, start] + per_row[rect, start]
    fill = area / float(n_rows * n_across)
    keep = fill >= min_fill
    rect, start, end, area, fill = rect[keep], start[keep], end[keep], area[keep], fill[keep]
    far = end.astype(np.float32) * np.float32(step)
    lateral = (lateral_sum[rect, end] - lateral_sum[rect, start] + lateral_row[rect, start]) / area
    theta, origin = angles[rect % n_angles], pivots[rect // n_angles]
    points = np.stack([
        origin[:, 0] + far * np.cos(theta) - lateral * np.sin(theta),
        origin[:, 1] + far * np.sin(theta) + lateral * np.cos(theta),
    ], axis=1).astype(np.float32)
    return points, fill.astype(np.float32), rect // n_angles


def reference_girdle_hypotheses(girdle, centre):
    centre = np.asarray(centre, np.float64)
    shoulders, scores = [], []
    for lean in LEANS_DEG:
        c, s = np.cos(np.radians(lean)), np.sin(np.radians(lean))
        rotation = np.array([[c, -s], [s, c]])
        for spread in SPREADS:
            for drop in DROPS:
                shoulders.append([centre + rotation @ ((shoulder - centre) * [spread, drop]) for shoulder in (girdle.left, girdle.right)])
                scores.append(c * abs(spread) * drop)
    return np.asarray(shoulders), np.asarray(scores)


def moving_arms(seed, shape=(120, 160)):
    """Energy of a few thick random strokes and blotches, like a frame of a moving person."""
    rng = np.random.default_rng(seed)
    energy = np.zeros(shape, np.uint8)
    for _ in range(4):
        a, b = rng.integers(0, shape[::-1], (2, 2))
        cv2.line(energy, tuple(map(int, a)), tuple(map(int, b)), 1, int(rng.integers(3, 10)))
    energy[rng.random(shape) < 0.01] = 1
    return energy


@pytest.mark.parametrize("seed", range(6))
def test_refine_shoulders_equals_the_one_arm_search_per_arm(seed):
    rng = np.random.default_rng(seed)
    energy = moving_arms(seed)
    shoulders, elbows = rng.uniform(10, 110, (2, 2)), rng.uniform(10, 110, (2, 2))
    width, radius = rng.uniform(4, 14), rng.uniform(3, 12)
    refined, coverage = refine_shoulders(energy, shoulders, elbows, width, radius)
    for k in range(2):
        expected, expected_coverage = reference_refine(energy, shoulders[k], elbows[k], width, radius)
        assert refined[k].tolist() == expected.tolist() and coverage[k] == expected_coverage
        assert refine_shoulder(energy, shoulders[k], elbows[k], width, radius)[0].tolist() == expected.tolist()
    still = refine_shoulders(np.zeros_like(energy), shoulders, elbows, width, radius)
    assert still[0].tolist() == shoulders.tolist() and still[1].tolist() == [0.0, 0.0]


@pytest.mark.parametrize("n", [0, 1, 5, 300, 2000])
@pytest.mark.parametrize("radius", [0.0, 4.0, 15.0])
@pytest.mark.parametrize("limit", [None, 1, 32])
def test_suppress_near_equals_plain_greedy_suppression(n, radius, limit):
    rng = np.random.default_rng(n)
    points = rng.uniform(0, 120, (n, 2)).astype(np.float32)
    scores = rng.integers(0, 6, n).astype(np.float32)  # many ties: the order must be stable
    kept, kept_scores = suppress_near(points, scores, radius, limit)
    expected, expected_scores = reference_suppress(points, scores, radius, limit)
    assert kept.tolist() == expected.tolist() and kept_scores.tolist() == expected_scores.tolist()


@pytest.mark.parametrize("seed", range(6))
def test_far_borders_equals_the_run_by_run_form(seed):
    pivots = np.random.default_rng(seed).uniform(20, 100, (7, 2))
    energy = moving_arms(seed)
    points, fill, pivot = far_borders(energy, pivots, length=30, width=9)
    expected = reference_far_borders(energy, pivots, length=30, width=9)
    assert points.tolist() == expected[0].tolist()
    assert fill.tolist() == expected[1].tolist() and pivot.tolist() == expected[2].tolist()


@pytest.mark.parametrize("seed", range(4))
def test_both_arms_at_once_equal_each_arm_alone(seed):
    girdle = shoulder_girdle((70, 10, 20, 20), "front", "face")
    head, energy = np.array([80.0, 20.0]), moving_arms(seed)
    found = detected_candidates(girdle, head, energy, [])
    length, width = 1.15 * girdle.upper_arm, girdle.arm_width
    radius = 0.3 * girdle.upper_arm
    for side in ("l", "r"):
        # An elbow's wrists come from rectangles about that elbow alone, whichever side it is.
        elbows = found[f"elbow_{side}"][0]
        points, scores, _ = reference_far_borders(energy, elbows, length, width)
        expected = reference_suppress(points, scores, radius, 32)
        assert found[f"wrist_{side}"][0].tolist() == expected[0].tolist()


@pytest.mark.parametrize("seed", range(20))
def test_girdle_hypotheses_equal_rotating_each_shoulder_alone(seed):
    rng = np.random.default_rng(seed)
    girdle = shoulder_girdle(tuple(rng.uniform(5, 200, 4)), str(rng.choice(["front", "left"])), "face")
    centre = rng.uniform(0, 300, 2)
    shoulders, scores = girdle_hypotheses(girdle, centre)
    expected, expected_scores = reference_girdle_hypotheses(girdle, centre)
    assert shoulders.tolist() == expected.tolist() and scores.tolist() == expected_scores.tolist()


@pytest.mark.parametrize("seed", range(10))
def test_best_first_is_the_stable_descending_argsort(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3000))
    # Many ties, both zeros, infinities, and distinct values.
    scores = rng.choice(np.array([-2.5, -0.0, 0.0, 1e-30, 0.25, 3.0, np.inf, -np.inf], np.float32), n)
    scores = np.where(rng.random(n) < 0.5, rng.normal(0, 10, n).astype(np.float32), scores)
    assert _best_first(scores).tolist() == np.argsort(-scores, kind="stable").tolist()


@pytest.mark.parametrize("spread", [10, 10**6, 2**62])
def test_first_of_each_equals_unique_first_indices(spread):
    rng = np.random.default_rng(spread % 1000)
    keys = rng.integers(-spread, spread, 2000, dtype=np.int64) // 3  # repeats, and a range too wide to pair
    keys[::7] = keys[0]
    groups = rng.integers(0, 2, len(keys))
    expected = np.sort(np.unique(np.stack([groups, keys], axis=1), axis=0, return_index=True)[1])
    assert _first_of_each(keys, groups, 2).tolist() == expected.tolist()
    assert _first_of_each(keys, np.zeros_like(keys), 1).tolist() == np.sort(np.unique(keys, return_index=True)[1]).tolist()


def test_norms_equal_numpys():
    vectors = np.random.default_rng(3).normal(0, 50, (500, 2)).astype(np.float32)
    assert _norms(vectors).tolist() == np.linalg.norm(vectors, axis=1).tolist()


@pytest.mark.parametrize("sizes", [(0, 0), (0, 40), (300, 1), (700, 1100)])
@pytest.mark.parametrize("radius", [0.0, 4.0, 15.0])
@pytest.mark.parametrize("limit", [None, 1, 32])
def test_suppress_near_each_equals_each_set_alone(sizes, radius, limit):
    rng = np.random.default_rng(sum(sizes))
    # The sets overlap in the image: only a set's own candidates suppress one another.
    sets = [(rng.uniform(0, 120, (n, 2)).astype(np.float32), rng.integers(0, 6, n).astype(np.float32)) for n in sizes]
    for (kept, kept_scores), (points, scores) in zip(suppress_near_each(sets, radius, limit), sets, strict=True):
        expected, expected_scores = reference_suppress(points, scores, radius, limit)
        assert kept.tolist() == expected.tolist() and kept_scores.tolist() == expected_scores.tolist()
