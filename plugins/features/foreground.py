"""The foreground against a still camera's background: what motion energy misses.

Motion energy (Eqs. 1–2) marks only what moved in the last τ frames, so an arm held still — the
guard arm of a punch, a hand resting on a hip — leaves no evidence, and the priors alone place it.
With a still camera the background is what a pixel shows most of the time: the median of a sparse
history of frames (one every ``every`` frames, the last ``samples`` of them). A person who stands
on one spot for longer than half that history becomes background, as in any median model; until the
first samples come in, the first frame is the background, and nothing is foreground.
"""

from __future__ import annotations

from collections import deque
from typing import ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.features.motion import grey_image
from plugins.messages import Frame, Mask
from workbench import Context, Input, Kind, Node, Output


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
            middle = (len(self.history) - 1) // 2
            self.background = np.partition(np.stack(self.history), middle, axis=0)[middle]
            self._since_sample = 0
        self._since_sample += 1
        return self.background


def foreground_mask(grey: np.ndarray, background: np.ndarray, threshold: int) -> np.ndarray:
    """Pixels whose grey level differs from the background's by more than ``threshold`` (0/1)."""
    difference = np.abs(grey.astype(np.int16) - background.astype(np.int16))
    return (difference > threshold).astype(np.uint8)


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
