import numpy as np
import pytest

from plugins.features.motion import (
    MotionEnergy,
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


def windows_of(node: MotionEnergy, frames: list[Frame]) -> list[dict]:
    """The node's outputs of every frame, each given its window of frames as the executor gives it."""
    window = node.window()
    return [node.process(t, image=frames[max(0, t - window.before) : t + window.after + 1])
            for t in range(len(frames))]


@pytest.mark.parametrize("tau", [1, 3, 4, 7])
@pytest.mark.parametrize("align", ["trailing", "centre"])
def test_node_energy_is_the_or_of_tau_differences_ending_at_or_about_the_frame(tau, align):
    rng = np.random.default_rng(tau)
    greys = rng.integers(0, 256, (20, 6, 7), dtype=np.uint8)
    frames = [Frame(frame=t, image=np.repeat(g[..., None], 3, axis=2)) for t, g in enumerate(greys)]
    params = MotionEnergy.Params(threshold=150, tau=tau, blur=0, close_radius=0, align=align)
    outputs = windows_of(MotionEnergy(params, Context(node_id="m")), frames)
    differences = np.stack([np.zeros((6, 7), np.uint8)]
                           + [frame_difference(a, b, 150) for a, b in zip(greys, greys[1:], strict=False)])
    after = tau // 2 if align == "centre" else 0  # D of the frames t + 1 … t + after OR-ed in
    expected = motion_energy_images(np.concatenate([differences, np.zeros((after, 6, 7), np.uint8)]), tau)[after:]
    assert differences[1:].any(axis=(1, 2)).all()  # every frame after the first has moved pixels
    assert np.array_equal(np.stack([o["difference"].mask for o in outputs]), differences)
    assert np.array_equal(np.stack([o["energy"].mask for o in outputs]), expected)


def test_centred_energy_is_the_trailing_energy_of_a_later_frame():
    frames = [Frame(frame=t, image=np.repeat(f[..., None], 3, axis=2)) for t, f in enumerate(moving_bar_frames(12))]
    def energies(align: str) -> list[list[int]]:
        params = MotionEnergy.Params(threshold=50, tau=5, blur=0, close_radius=0, align=align)
        return [o["energy"].mask[0].nonzero()[0].tolist()
                for o in windows_of(MotionEnergy(params, Context(node_id="m")), frames)]
    trailing, centred = energies("trailing"), energies("centre")
    # The bar covers columns t … t+2 at frame t: the centred band is about it, the trailing behind.
    assert centred[6] == list(range(3, 11)) and trailing[6] == list(range(1, 9))
    assert centred[:10] == trailing[2:]


def test_node_emits_difference_and_energy_per_frame():
    node = MotionEnergy(MotionEnergy.Params(threshold=50, tau=3, blur=0, close_radius=0), Context(node_id="m"))
    frames = moving_bar_frames(6)
    # One frame per call, in order, as a streaming caller gives them: the node keeps the rest.
    outputs = [node.process(t, image=[Frame(frame=t, image=np.repeat(f[..., None], 3, axis=2))])
               for t, f in enumerate(frames)]
    assert outputs[0]["difference"].mask.sum() == 0
    assert outputs[1]["difference"].mask[0].nonzero()[0].tolist() == [0, 3]
    assert outputs[5]["energy"].mask[0].nonzero()[0].tolist() == [2, 3, 4, 5, 6, 7]
