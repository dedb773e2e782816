"""The foreground against a still camera's background: what motion energy misses.

Motion energy (Eqs. 1–2) marks only what moved in the last τ frames, so an arm held still — the
guard arm of a punch, a hand resting on a hip — leaves no evidence, and the priors alone place it.
With a still camera the background is what a pixel shows most of the time: the median of a sparse
history of frames (one every ``every`` frames, the last ``samples`` of them). A person who stands
on one spot for longer than half that history becomes background, as in any median model; until the
first samples come in, the first frame is the background, and nothing is foreground.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Sequence
from typing import ClassVar

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.features.motion import grey_image
from plugins.messages import Frame, Mask
from workbench import Context, Input, Kind, Node, Output


@functools.cache
def median_network(count: int) -> tuple[tuple[int, int, bool, bool], ...]:
    """The compare-exchanges of Batcher's odd–even merge sort of ``count`` wires (Knuth, *The Art
    of Computer Programming* vol. 3, §5.3.4) that the lower median, wire ``(count − 1) // 2``,
    depends on, in order: ``(a, b, low, high)`` puts the smaller of wires ``a < b`` on ``a`` when
    ``low`` and the larger on ``b`` when ``high`` (an output nothing reads is not computed).

    The network is that of the next power of two, less the exchanges with a wire past ``count``:
    an absent value is larger than every other, and such an exchange leaves them where they are.
    """
    size = 1 << max(count - 1, 0).bit_length()
    exchanges = []
    merged = 1
    while merged < size:
        apart = merged
        while apart >= 1:
            for start in range(apart % merged, size - apart, 2 * apart):
                for offset in range(apart):
                    a = start + offset
                    if a // (2 * merged) == (a + apart) // (2 * merged) and a + apart < count:
                        exchanges.append((a, a + apart))
            apart //= 2
        merged *= 2
    needed, kept = {(count - 1) // 2}, []
    for a, b in reversed(exchanges):
        if a in needed or b in needed:
            kept.append((a, b, a in needed, b in needed))
            needed |= {a, b}
    return tuple(reversed(kept))


def lower_median(images: Sequence[np.ndarray]) -> np.ndarray:
    """Per pixel the lower median of ``images`` (uint8, of one shape), the ``(n − 1) // 2``-th
    smallest of the ``n``: ``np.partition(np.stack(images), (n − 1) // 2, axis=0)`` at that index.

    By the :func:`median_network` of whole images, OpenCV's minimum and maximum: a tenth or less
    of the cost of numpy's partition, which selects along the first axis pixel by pixel.
    """
    wires = list(images)
    for a, b, low, high in median_network(len(wires)):
        smaller, larger = wires[a], wires[b]
        if low:
            wires[a] = cv2.min(smaller, larger)
        if high:
            wires[b] = cv2.max(smaller, larger)
    return wires[(len(wires) - 1) // 2]


class MedianBackground:
    """A per-pixel median over a sparse, bounded history of grey frames."""

    def __init__(self, every: int, samples: int) -> None:
        self.every = every
        self.history: deque[np.ndarray] = deque(maxlen=samples)
        self.background: np.ndarray | None = None
        self._since_sample = 0

    def update(self, grey: np.ndarray) -> np.ndarray:
        """Take ``grey`` into the history when a sample is due; the background to compare it to."""
        if self.background is not None and self.background.shape != grey.shape:
            self.history.clear()
            self.background = None
        if self.background is None or self._since_sample >= self.every:
            self.history.append(grey)
            # The lower median (a sample itself, so still uint8), recomputed only when a sample
            # arrives: its cost is spread over `every` frames.
            self.background = lower_median(self.history)
            self._since_sample = 0
        self._since_sample += 1
        return self.background


def foreground_mask(grey: np.ndarray, background: np.ndarray, threshold: int) -> np.ndarray:
    """Pixels whose grey level differs from the background's by more than ``threshold`` (0/1)."""
    return (cv2.absdiff(grey, background) > threshold).view(np.uint8)


class ForegroundParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    every: int = Field(5, ge=1, description="frames between background samples")
    samples: int = Field(15, ge=1, description="background samples kept (the median's history)")
    threshold: int = Field(20, ge=0, le=255, description="grey-level difference of the foreground")


class Foreground(Node):
    """Foreground pixels against a running median background (a still camera)."""

    name = "features.foreground"
    kind = Kind.STREAM
    inputs = {"image": Input(Frame)}
    outputs = {"foreground": Output(Mask, doc="pixels that differ from the median background")}
    Params: ClassVar[type[BaseModel]] = ForegroundParams
    doc = "Foreground against a median background of a still camera (limb evidence where motion has none)."

    def __init__(self, params: ForegroundParams, context: Context) -> None:
        super().__init__(params, context)
        self.background = MedianBackground(params.every, params.samples)

    def process(self, frame: int, image: Frame) -> dict[str, Mask]:
        grey = grey_image(image.image)
        background = self.background.update(grey)
        return {"foreground": Mask(mask=foreground_mask(grey, background, self.params.threshold))}
