"""Motion features of Gao & Shi (paper 000, §1.2 and §4.1.1): frame differences and motion-energy images."""

from __future__ import annotations

from typing import ClassVar, Literal

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.messages import Frame, Mask
from workbench import Context, Input, Kind, Node, Output, Window


def grey_image(image: np.ndarray, blur: int = 0) -> np.ndarray:
    """The grey level of a BGR image, optionally Gaussian-blurred (odd kernel ``blur``, 0 = none)."""
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    if blur > 1:
        grey = cv2.GaussianBlur(grey, (blur | 1, blur | 1), 0)
    return grey


def _disc(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def frame_difference(
    previous: np.ndarray,
    current: np.ndarray,
    threshold: float,
    open_radius: int = 0,
    close_radius: int = 0,
) -> np.ndarray:
    """The binary motion image D(x, y, t) = [|I_t − I_{t−1}| > threshold] (Gao & Shi, Eq. 1).

    Parameters
    ----------
    previous, current : ndarray
        Grey images I_{t−1} and I_t (H×W, any integer or float dtype).
    threshold : float
        Grey-level difference above which a pixel is in motion.
    open_radius, close_radius : int
        Radii of a morphological opening (removes isolated noise pixels) and then a closing (fills
        pinholes inside moving limbs); 0 skips either.

    Returns
    -------
    ndarray
        H×W uint8 in {0, 1}.

    Examples
    --------
    >>> a = np.zeros((4, 4), np.uint8); b = a.copy(); b[1, 2] = 50
    >>> frame_difference(a, b, 20)[1, 2]
    1
    """
    diff = cv2.absdiff(np.asarray(previous), np.asarray(current))
    moving = (diff > threshold).astype(np.uint8)
    if open_radius > 0:
        moving = cv2.morphologyEx(moving, cv2.MORPH_OPEN, _disc(open_radius))
    if close_radius > 0:
        moving = cv2.morphologyEx(moving, cv2.MORPH_CLOSE, _disc(close_radius))
    return moving


def motion_energy_images(differences: np.ndarray, tau: int) -> np.ndarray:
    """Motion-energy images E_τ(x, y, t) = OR_{i=0..τ−1} D(x, y, t−i) (Gao & Shi, Eq. 2; Bobick 2001).

    Frames before the first count as still, so E_τ at t < τ−1 ORs only the frames there are.

    Parameters
    ----------
    differences : ndarray
        T×H×W binary motion images D, in frame order.
    tau : int
        Temporal duration τ ≥ 1 of the MEI.

    Returns
    -------
    ndarray
        T×H×W uint8 in {0, 1}.
    """
    if tau < 1:
        raise ValueError(f"tau must be at least 1, got {tau}")
    moving = np.asarray(differences) > 0
    counts = np.cumsum(moving, axis=0, dtype=np.int32)
    window = counts.copy()
    window[tau:] -= counts[:-tau]
    return (window > 0).astype(np.uint8)


class MotionEnergyParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    threshold: float = Field(12.0, description="grey-level difference for a moving pixel")
    tau: int = Field(5, ge=1, description="frames OR-ed into the motion-energy image (τ of Eq. 2)")
    align: Literal["trailing", "centre"] = Field(
        "trailing",
        description="E_τ of frame t from the τ frames ending at t (Eq. 2), or from those centred on t",
    )
    blur: int = Field(3, ge=0, description="Gaussian blur kernel before differencing (0 = none)")
    open_radius: int = Field(0, ge=0, description="opening radius on D, removes noise specks")
    close_radius: int = Field(1, ge=0, description="closing radius on D, fills pinholes")


class MotionEnergy(Node):
    """Grey frame differencing D and the motion-energy image E_τ (Gao & Shi, Eqs. 1–2).

    Eq. 2's E_τ at frame t ORs the τ frames' D that end at t, so a moving limb's evidence is where
    the limb was over those frames, (τ − 1)/2 frames behind where it is at t. ``align: centre``
    ORs the τ frames centred on t instead, at (τ − 1)/2 frames of latency (a window node: the
    frames after t must have arrived). Each frame's grey image and D are worked out once and kept
    while a window still needs them, so a caller may also pass one frame at a time, in order.
    """

    name = "features.motion_energy"
    kind = Kind.WINDOWED
    inputs = {"image": Input(Frame)}
    outputs = {
        "difference": Output(Mask, doc="D(x,y,t): pixels that changed since the last frame"),
        "energy": Output(Mask, doc="E_τ(x,y,t): pixels that changed in the τ frames ending at (or about) t"),
    }
    Params: ClassVar[type[BaseModel]] = MotionEnergyParams
    doc = "Frame differencing and motion-energy images (paper 000, §1.2)."

    def __init__(self, params: MotionEnergyParams, context: Context) -> None:
        super().__init__(params, context)
        self.grey: dict[int, np.ndarray] = {}
        self.moved: dict[int, np.ndarray] = {}

    def window(self) -> Window:
        # One frame before the first D OR-ed: its grey image is that D's I_{t−1}.
        return Window(self.params.tau + 1, align=self.params.align)

    def _difference(self, frame: int) -> np.ndarray:
        if frame not in self.moved:
            p, grey = self.params, self.grey[frame]
            previous = self.grey.get(frame - 1)
            if previous is None or previous.shape != grey.shape:
                previous = grey  # the first frame, or a new size: nothing has moved yet
            self.moved[frame] = frame_difference(previous, grey, p.threshold, p.open_radius, p.close_radius)
        return self.moved[frame]

    def process(self, frame: int, image: list[Frame]) -> dict[str, Mask]:
        window = self.window()
        first = frame - window.before + 1  # the first frame whose D is OR-ed
        for message in image:
            if message.frame not in self.grey:
                self.grey[message.frame] = grey_image(message.image, self.params.blur)
        for old in [f for f in self.grey if f < first - 1]:
            del self.grey[old]
            self.moved.pop(old, None)
        difference = self._difference(frame)
        ored = [self._difference(f) for f in range(first, frame + window.after + 1) if f in self.grey]
        energy = np.zeros_like(difference)
        for moved in ored:
            if moved.shape == difference.shape:
                np.bitwise_or(energy, moved, out=energy)
        return {"difference": Mask(mask=difference), "energy": Mask(mask=energy)}
