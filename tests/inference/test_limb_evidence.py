"""Limb evidence: the fast row-interval counter against the per-pair brute-force baseline."""

from __future__ import annotations

import numpy as np
import pytest

from plugins.inference.limb_evidence import (
    Limb,
    MotionPixelSums,
    _pairs_within,
    band_contrast,
    limb_band_contrast,
    limb_counts,
    limb_pixel_counts,
    limb_pixel_counts_brute_force,
    log_limb_likelihood,
)


@pytest.mark.parametrize("width", [1.0, 4.5, 9.0, 20.0])
def test_fast_equals_brute_force_on_random_rectangles(width):
    rng = np.random.default_rng(int(width * 10))
    mask = (rng.random((60, 80)) < 0.4).astype(np.uint8)
    # Endpoints partly outside the image, at every angle and length.
    starts = rng.uniform([-10, -10], [90, 70], (15, 2))
    ends = rng.uniform([-10, -10], [90, 70], (20, 2))
    fast = limb_pixel_counts(mask, starts, ends, width)
    np.testing.assert_array_equal(fast, limb_pixel_counts_brute_force(mask, starts, ends, width))
    assert fast.max() > 0


@pytest.mark.parametrize("width", [4.0, 8.0, 5.0])
def test_fast_equals_brute_force_on_an_integer_candidate_grid(width):
    # Integer endpoints put many pixel centres exactly on rectangle borders (axis-aligned and
    # diagonal limbs): both counters must count them alike.
    rng = np.random.default_rng(int(width))
    mask = (rng.random((48, 48)) < 0.5).astype(np.uint8)
    xs, ys = np.meshgrid(np.arange(4, 45, 8), np.arange(4, 45, 8))
    grid = np.stack([xs.ravel(), ys.ravel()], 1).astype(np.float64)
    fast = limb_pixel_counts(mask, grid, grid, width, max_length=24.0)
    np.testing.assert_array_equal(fast, limb_pixel_counts_brute_force(mask, grid, grid, width, 24.0))
    # A vertical limb of width 4 from (20, 4) to (20, 12) on a full mask: columns 18..22 (borders
    # included) × rows 4..12.
    full = np.ones((30, 30), np.uint8)
    assert limb_pixel_counts(full, [[20.0, 4.0]], [[20.0, 12.0]], 4.0)[0, 0] == 5 * 9


@pytest.mark.parametrize("fraction", [(0.0, 0.0), (0.5, 0.5), (0.25, 0.75)])
def test_shapes_shared_by_a_shifted_grid_count_as_the_brute_force(fraction):
    # On a grid every pair of one offset has the same rectangle up to an integer shift: the
    # intervals worked out once for it must count each pair as the brute force does, at every
    # fractional placement, next to the image's borders and across them.
    rng = np.random.default_rng(7)
    mask = (rng.random((40, 56)) < 0.5).astype(np.uint8)
    xs, ys = np.meshgrid(np.arange(-4, 60, 6), np.arange(-4, 44, 6))
    grid = np.stack([xs.ravel(), ys.ravel()], 1) + np.asarray(fraction)
    fast = limb_pixel_counts(mask, grid, grid, 5.0, max_length=20.0)
    np.testing.assert_array_equal(fast, limb_pixel_counts_brute_force(mask, grid, grid, 5.0, 20.0))


def test_rectangles_far_out_of_the_image_pad_for_the_call():
    rng = np.random.default_rng(8)
    mask = (rng.random((30, 40)) < 0.5).astype(np.uint8)
    # Starts beyond the prefix sums' margin, limbs reaching back into the image.
    starts = np.array([[-100.0, 10.0], [20.0, 140.0], [150.5, -90.25]])
    ends = np.array([[25.0, 12.0], [18.0, 5.0], [30.0, 20.0]])
    sums = MotionPixelSums.from_mask(mask, margin=4)
    fast = limb_pixel_counts(sums, starts, ends, 6.0)
    np.testing.assert_array_equal(fast, limb_pixel_counts_brute_force(mask, starts, ends, 6.0))
    assert fast.max() > 0
    np.testing.assert_array_equal(sums.rows, MotionPixelSums.from_mask(mask).rows)


def test_several_limbs_and_layers_in_one_pass_equal_one_at_a_time():
    rng = np.random.default_rng(9)
    energy, foreground = ((rng.random((48, 64)) < p).astype(np.uint8) for p in (0.2, 0.6))
    shoulder, elbows, wrists = rng.uniform(0, 48, (1, 2)), rng.uniform(0, 64, (12, 2)), rng.uniform(0, 48, (15, 2))
    # Rounded points share shapes across pairs.
    limbs = [Limb(shoulder, elbows, 25.0), Limb(elbows, wrists, 30.0), Limb(np.round(elbows), np.round(wrists))]
    layers = [(energy, 4.0), (foreground, 4.0), (foreground, 12.0)]
    counts = limb_counts(layers, limbs)
    assert [c.shape for c in counts] == [(3, 1, 12), (3, 12, 15), (3, 12, 15)]
    for limb, limb_count in zip(limbs, counts, strict=True):
        for layer, (image, width) in zip(limb_count, layers, strict=True):
            np.testing.assert_array_equal(
                layer, limb_pixel_counts_brute_force(image, limb.starts, limb.ends, width, limb.max_length)
            )
    np.testing.assert_array_equal(
        band_contrast(counts[1][1], counts[1][2]),
        limb_band_contrast(foreground, elbows, wrists, 4.0, max_length=30.0),
    )
    assert [c.shape for c in limb_counts([(energy, 4.0)], [Limb(elbows[:0], wrists)])] == [(1, 0, 15)]


def test_short_limbs_with_a_length_limit():
    rng = np.random.default_rng(1)
    mask = (rng.random((50, 50)) < 0.5).astype(np.uint8)
    starts = rng.uniform(0, 50, (40, 2))
    ends = starts[:20] + rng.normal(0, 8, (20, 2))
    fast = limb_pixel_counts(MotionPixelSums.from_mask(mask), starts, ends, 5.0, max_length=10.0)
    slow = limb_pixel_counts_brute_force(mask, starts, ends, 5.0, max_length=10.0)
    np.testing.assert_array_equal(fast, slow)
    lengths = np.linalg.norm(starts[:, None] - ends[None], axis=2)
    assert np.all(fast[lengths > 10.0] == 0)


def test_known_counts_of_axis_aligned_and_diagonal_limbs():
    mask = np.ones((40, 40), np.uint8)
    # Vertical limb x=20.5 from y=5.5 to 15.5, width 3: columns 19..22 lie within |x−20.5| ≤ 1.5 →
    # 4 columns, rows 6..15 → 10 rows.
    assert limb_pixel_counts(mask, [[20.5, 5.5]], [[20.5, 15.5]], 3.0)[0, 0] == 40
    # The same limb horizontally.
    assert limb_pixel_counts(mask, [[5.5, 20.5]], [[15.5, 20.5]], 3.0)[0, 0] == 40
    # A diagonal limb from (5.25, 5) to (15.25, 15), width 0.4: only centres (x, x) lie within
    # 0.2 of its axis (at distance 0.177); x runs 6..15 along it → 10 pixels.
    assert limb_pixel_counts(mask, [[5.25, 5.0]], [[15.25, 15.0]], 0.4)[0, 0] == 10
    # Zero-length limbs contain nothing; an empty mask gives nothing.
    assert limb_pixel_counts(mask, [[3.0, 3.0]], [[3.0, 3.0]], 5.0)[0, 0] == 0
    assert limb_pixel_counts(np.zeros_like(mask), [[5.0, 5.0]], [[30.0, 9.0]], 5.0)[0, 0] == 0


def test_the_count_is_the_rectangle_area_on_a_full_mask():
    rng = np.random.default_rng(4)
    mask = np.ones((400, 400), np.uint8)
    starts = rng.uniform(150, 250, (10, 2))
    ends = starts + rng.normal(0, 60, (10, 2))
    counts = np.diag(limb_pixel_counts(mask, starts, ends, 12.0))
    area = 12.0 * np.linalg.norm(ends - starts, axis=1)
    # A unit pixel lattice holds about one centre per unit of area, within the border's length.
    assert np.all(np.abs(counts - area) <= 2 * (12.0 + np.linalg.norm(ends - starts, axis=1)) + 4)


def test_logistic_of_eq_5():
    log_p = log_limb_likelihood(np.array([0.0, 20.0, 1e6]), scale=5.0, offset=20.0)
    np.testing.assert_allclose(np.exp(log_p), [1 / (1 + np.exp(4.0)), 0.5, 1.0])
    np.testing.assert_allclose(np.exp(log_limb_likelihood(np.array([0.0]), scale=1.0)), [0.5])
    with pytest.raises(ValueError):
        log_limb_likelihood(np.array([1.0]), scale=0.0)


def test_band_contrast_tells_a_limb_from_a_blob():
    band = np.zeros((60, 60), np.uint8)
    band[10:50, 27:33] = 1  # a vertical limb 6 px wide
    blob = np.ones((60, 60), np.uint8)  # a torso: the flanks are full too
    top, bottom = np.array([[30.0, 12.0]]), np.array([[30.0, 48.0]])
    along = limb_band_contrast(band, top, bottom, width=6.0)[0, 0]
    assert along == limb_pixel_counts(band, top, bottom, width=6.0)[0, 0]  # empty flanks
    # On a full mask the flanks cancel the limb up to the border pixels both rectangles include
    # (one column of the 37 rows spanned).
    assert abs(limb_band_contrast(blob, top, bottom, width=6.0)[0, 0]) <= 37 < along / 5
    across = limb_band_contrast(band, np.array([[12.0, 30.0]]), np.array([[48.0, 30.0]]), width=6.0)
    assert across[0, 0] < along / 10  # crossing the band, the flanks hold as much of it


@pytest.mark.parametrize("n_starts", [3, 12])  # few pairs (one run per width), and many
def test_axis_aligned_limbs_between_pixel_centres_count_nothing_beside_longer_ones(n_starts):
    # An exactly horizontal or vertical limb shorter than a pixel, between two centres, spans no
    # line at all; counted in one run with limbs that span many, it must still count 0.
    rng = np.random.default_rng(n_starts)
    mask = np.ones((60, 80), np.uint8)
    starts = rng.integers(10, 50, (n_starts, 2)) + 0.4
    ends = np.concatenate([starts + [[0.14, 0.0]], starts + [[0.0, -0.3]], rng.uniform(0, 60, (n_starts, 2))])
    fast = limb_counts([(mask, 8.0), (mask, 24.0)], [Limb(starts, ends)])[0]
    for layer, width in zip(fast, (8.0, 24.0), strict=True):
        np.testing.assert_array_equal(layer, limb_pixel_counts_brute_force(mask, starts, ends, width))
    short = np.arange(n_starts)
    assert fast[:, short, short].max() == 0 and fast[:, short, short + n_starts].max() == 0


def test_limbs_sharing_end_points_count_as_one_at_a_time():
    # Two sides' wrists may hold the same detected hand: pairs are still told apart (each its
    # own rectangle), and an integer grid of shared points still shares its shapes.
    rng = np.random.default_rng(12)
    mask = (rng.random((70, 90)) < 0.4).astype(np.uint8)
    hands = rng.uniform(0, 70, (3, 2))
    elbows_l, elbows_r = rng.uniform(0, 70, (20, 2)), rng.uniform(0, 70, (18, 2))
    wrists_l = np.concatenate([hands, rng.uniform(0, 70, (15, 2))])
    wrists_r = np.concatenate([rng.uniform(0, 70, (14, 2)), hands])
    grid = np.stack(np.meshgrid(np.arange(5, 65, 6.0), np.arange(5, 65, 6.0)), -1).reshape(-1, 2)
    limbs = [Limb(elbows_l, wrists_l, 40.0), Limb(elbows_r, wrists_r, 40.0), Limb(grid, grid, 20.0)]
    layers = [(mask, 5.0), (mask, 15.0)]
    together = limb_counts(layers, limbs)
    for limb, counts in zip(limbs, together, strict=True):
        np.testing.assert_array_equal(counts, limb_counts(layers, [limb])[0])
        for layer, (_, width) in zip(counts, layers, strict=True):
            np.testing.assert_array_equal(
                layer, limb_pixel_counts_brute_force(mask, limb.starts, limb.ends, width, limb.max_length)
            )


@pytest.mark.parametrize("shape", [(40, 60), (300, 20), (20, 600), (256, 256)])
def test_prefix_sums_count_the_set_pixels_before_each_column_and_row(shape):
    # Sums are taken in 8-bit runs of 255 lines and carried: lines longer than that, nearly
    # full, must still count exactly.
    rng = np.random.default_rng(sum(shape))
    mask = (rng.random(shape) < 0.9).astype(np.uint8)
    sums = MotionPixelSums.from_mask(mask)
    for table, image in ((sums.rows, mask), (sums.columns, mask.T)):
        expected = np.concatenate([np.zeros((len(image), 1), int), np.cumsum(image, axis=1)], axis=1)
        np.testing.assert_array_equal(table, expected)
    np.testing.assert_array_equal(MotionPixelSums.from_mask(mask, margin=2).rows, sums.rows)


def test_pairs_within_a_length_are_those_hypot_keeps():
    # The squares decide every pair but those within rounding of the limit, which hypot decides:
    # grid points at exact limit distances (3-4-5, diagonals), random points, no limit at all.
    rng = np.random.default_rng(11)
    grid = np.stack(np.meshgrid(np.arange(0, 64, 8.0), np.arange(0, 48, 8.0)), -1).reshape(-1, 2)
    limits = (40.0, 8 * np.sqrt(13.0), 8 * np.sqrt(2.0), 0.0, np.inf)
    cases = [(grid, grid, limit) for limit in limits]
    cases += [(rng.uniform(-20, 80, (25, 2)), rng.uniform(-20, 80, (30, 2)), rng.uniform(1, 60))
              for _ in range(20)]
    for starts, ends, limit in cases:
        delta = ends[None] - starts[:, None]
        length = np.hypot(delta[..., 0], delta[..., 1])
        np.testing.assert_array_equal(
            _pairs_within(starts, ends, limit), np.flatnonzero((length > 0) & (length <= limit))
        )


def test_pairs_of_one_shape_found_among_scattered_offsets_count_as_the_brute_force():
    # Two far-apart clusters of grid points: more possible offsets than pairs, so the shapes are
    # found by sorting their keys instead of marking them in a table.
    rng = np.random.default_rng(12)
    mask = (rng.random((120, 160)) < 0.4).astype(np.uint8)
    cluster = np.stack(np.meshgrid(np.arange(0, 24, 6.0), np.arange(0, 24, 6.0)), -1).reshape(-1, 2)
    starts = np.concatenate([cluster + [4.5, 4.5], cluster + [130.5, 90.5]])
    ends = np.concatenate([cluster + [10.0, 2.0], cluster + [120.0, 95.0]])
    fast = limb_pixel_counts(mask, starts, ends, 5.0)
    np.testing.assert_array_equal(fast, limb_pixel_counts_brute_force(mask, starts, ends, 5.0))
