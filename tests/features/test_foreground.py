"""The still camera's median background and its foreground."""

from __future__ import annotations

import numpy as np
import pytest

from plugins.features.foreground import Foreground, MedianBackground, foreground_mask, lower_median
from plugins.messages import Frame
from workbench import Context


def scene(x: int, shape=(60, 80)) -> np.ndarray:
    """A textured background with a dark 10×10 square at column ``x``."""
    rows, columns = np.indices(shape)
    image = (100 + 40 * np.sin(columns / 5.0) + 20 * np.cos(rows / 7.0)).astype(np.uint8)
    image[20:30, x:x + 10] = 10
    return image


def test_the_background_is_the_lower_median_of_the_samples():
    background = MedianBackground(every=1, samples=4)
    for value in (10, 200, 30, 40):
        result = background.update(np.full((2, 2), value, np.uint8))
    # samples 10, 200, 30, 40: the lower median is 30
    np.testing.assert_array_equal(result, np.full((2, 2), 30, np.uint8))


@pytest.mark.parametrize("count", range(1, 17))
def test_the_median_network_selects_the_lower_median_of_every_zero_one_input(count):
    # By the 0-1 principle a comparator network that selects the k-th smallest of every 0/1
    # input selects it of every input: each of the 2^count inputs is one pixel here.
    bits = ((np.arange(2**count)[None, :] >> np.arange(count)[:, None]) & 1).astype(np.uint8)
    median = lower_median([row[None] for row in bits])
    np.testing.assert_array_equal(median[0], np.sort(bits, axis=0)[(count - 1) // 2])


@pytest.mark.parametrize("count", [1, 2, 5, 15, 16, 17, 31])
def test_the_lower_median_is_numpys_partition(count):
    images = list(np.random.default_rng(count).integers(0, 256, (count, 9, 7), dtype=np.uint8))
    middle = (count - 1) // 2
    np.testing.assert_array_equal(lower_median(images), np.partition(np.stack(images), middle, axis=0)[middle])


def test_only_every_nth_frame_is_sampled_and_the_history_is_bounded():
    background = MedianBackground(every=3, samples=2)
    for frame in range(10):
        background.update(np.full((2, 2), frame, np.uint8))
    assert [int(h[0, 0]) for h in background.history] == [6, 9]


def test_a_moving_square_is_foreground_and_the_scene_is_not():
    node = Foreground(Foreground.Params(every=2, samples=9), Context(node_id="fg"))
    masks = [node.process(t, Frame(image=scene(5 + 3 * t)))["foreground"].mask for t in range(18)]
    assert not masks[0].any()  # the first frame is its own background
    last = masks[-1]
    x = 5 + 3 * 17
    assert last[20:30, x:x + 10].mean() == 1.0
    outside = np.ones_like(last, bool)
    outside[20:30, x:x + 10] = False
    assert last[outside].mean() < 0.01


def test_a_shape_change_restarts_the_background():
    background = MedianBackground(every=1, samples=3)
    background.update(np.zeros((4, 4), np.uint8))
    result = background.update(np.full((2, 3), 7, np.uint8))
    assert result.shape == (2, 3) and len(background.history) == 1
    assert not foreground_mask(np.full((2, 3), 7, np.uint8), result, 20).any()
