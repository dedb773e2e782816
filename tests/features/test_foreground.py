"""The still camera's median background and its foreground."""

from __future__ import annotations

import numpy as np

from plugins.features.foreground import Foreground, MedianBackground, foreground_mask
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
