import numpy as np
import pytest

from plugins.features.motion import (
    MotionEnergy,
    MotionEnergyState,
    frame_difference,
    motion_energy_images,
)
from plugins.messages import Frame
from workbench import Context


def moving_bar_frames(count: int, width: int = 40, bar: int = 3) -> np.ndarray:
    """Grey frames of a white vertical bar stepping one column right per frame."""
    frames = np.zeros((count, 10, width), np.uint8)
    for t in range(count):
        frames[t, :, t : t + bar] = 255
    return frames


def test_frame_difference_marks_exactly_the_changed_pixels():
    a = np.zeros((5, 5), np.uint8)
    b = a.copy()
    b[2, 3] = 40
    b[0, 0] = 10
    assert frame_difference(a, b, threshold=20).tolist() == (b > 20).astype(np.uint8).tolist()


def test_motion_energy_of_a_moving_bar_is_the_swept_band():
    tau, frames = 4, moving_bar_frames(12)
    differences = np.stack([np.zeros_like(frames[0])] + [
        frame_difference(frames[t - 1], frames[t], 100) for t in range(1, len(frames))
    ])
    energy = motion_energy_images(differences, tau)
    for t in range(tau, len(frames)):
        # D(t−i) marks column t−i−1 (uncovered) and t−i+2 (newly covered), for i < τ.
        expected = np.zeros(frames.shape[2], np.uint8)
        for i in range(tau):
            expected[[t - i - 1, t - i + 2]] = 1
        assert energy[t][0].tolist() == expected.tolist()
        assert (energy[t] == energy[t][0]).all()


@pytest.mark.parametrize("tau", [1, 3, 7])
def test_streaming_state_equals_the_or_over_tau_frames(tau):
    rng = np.random.default_rng(tau)
    differences = (rng.random((20, 6, 7)) < 0.1).astype(np.uint8)
    state = MotionEnergyState((6, 7), tau)
    streamed = np.stack([state.update(d, t) for t, d in enumerate(differences)])
    brute = np.stack([differences[max(0, t - tau + 1) : t + 1].max(axis=0) for t in range(20)])
    assert (streamed == brute).all()
    assert (motion_energy_images(differences, tau) == brute).all()


def test_node_emits_difference_and_energy_per_frame():
    node = MotionEnergy(MotionEnergy.Params(threshold=50, tau=3, blur=0, close_radius=0), Context(node_id="m"))
    frames = moving_bar_frames(6)
    outputs = [node.process(t, image=Frame(image=np.repeat(f[..., None], 3, axis=2))) for t, f in enumerate(frames)]
    assert outputs[0]["difference"].mask.sum() == 0
    assert outputs[1]["difference"].mask[0].nonzero()[0].tolist() == [0, 3]
    assert outputs[5]["energy"].mask[0].nonzero()[0].tolist() == [2, 3, 4, 5, 6, 7]
