"""Motion features of Gao & Shi (paper 000, §1.2 and §4.1.1): frame differences and motion-energy images."""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.messages import Frame, Mask
from workbench import Context, Input, Kind, Node, Output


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


class MotionEnergyState:
    """Streaming E_τ in O(H·W) per frame whatever τ: each pixel keeps the last frame it moved in.

    E_τ(t) is then exactly ``t − last_moved < τ``, the same as the OR over a ring of τ masks
    (:func:`motion_energy_images`) without storing them.
    """

    def __init__(self, shape: tuple[int, int], tau: int) -> None:
        if tau < 1:
            raise ValueError(f"tau must be at least 1, got {tau}")
        self.tau = tau
        self.last_moved = np.full(shape, np.iinfo(np.int32).min // 2, dtype=np.int32)

    def update(self, difference: np.ndarray, t: int) -> np.ndarray:
        """Record D at frame ``t`` (frames in increasing order) and return E_τ at ``t``."""
        self.last_moved[difference > 0] = t
        return ((t - self.last_moved) < self.tau).astype(np.uint8)


class MotionEnergyParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    threshold: float = Field(12.0, description="grey-level difference for a moving pixel")
    tau: int = Field(5, ge=1, description="frames OR-ed into the motion-energy image (τ of Eq. 2)")
    blur: int = Field(3, ge=0, description="Gaussian blur kernel before differencing (0 = none)")
    open_radius: int = Field(0, ge=0, description="opening radius on D, removes noise specks")
    close_radius: int = Field(1, ge=0, description="closing radius on D, fills pinholes")


class MotionEnergy(Node):
    """Grey frame differencing D and the motion-energy image E_τ (Gao & Shi, Eqs. 1–2)."""

    name = "features.motion_energy"
    kind = Kind.STREAM
    inputs = {"image": Input(Frame)}
    outputs = {
        "difference": Output(Mask, doc="D(x,y,t): pixels that changed since the last frame"),
        "energy": Output(Mask, doc="E_τ(x,y,t): pixels that changed in the last τ frames"),
    }
    Params: ClassVar[type[BaseModel]] = MotionEnergyParams
    doc = "Frame differencing and motion-energy images (paper 000, §1.2)."

    def __init__(self, params: MotionEnergyParams, context: Context) -> None:
        super().__init__(params, context)
        self.previous: np.ndarray | None = None
        self.state: MotionEnergyState | None = None

    def process(self, frame: int, image: Frame) -> dict[str, Mask]:
        p = self.params
        grey = grey_image(image.image, p.blur)
        if self.previous is None or self.previous.shape != grey.shape:
            self.previous = grey
            self.state = MotionEnergyState(grey.shape, p.tau)
        difference = frame_difference(self.previous, grey, p.threshold, p.open_radius, p.close_radius)
        self.previous = grey
        assert self.state is not None
        energy = self.state.update(difference, frame)
        return {"difference": Mask(mask=difference), "energy": Mask(mask=energy)}
