"""Image features that several plugins read: the tracked face and the skin-coloured blobs."""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field

from workbench.messages import Message


class Face(BaseModel):
    """One face (or head) box in pixels.

    ``source`` says what found it this frame: ``frontal`` or ``profile_left`` / ``profile_right``
    (a Haar cascade), ``skin_head`` (the head as a skin blob, when no cascade fires, e.g. on a
    rendered figure without a face), or ``tracked`` (carried over from earlier frames by template
    matching after a missed detection). ``view`` is the view angle the detector implies:
    ``front``, ``left`` (the person turned to their own left) or ``right``.
    """

    model_config = ConfigDict(extra="forbid")
    x: float
    y: float
    w: float
    h: float
    score: float = 1.0
    source: str = "frontal"
    view: str = "front"
    encloses: str = "face"

    @property
    def tracked(self) -> bool:
        """True when the box was carried over from earlier frames rather than detected."""
        return self.source == "tracked"

    @property
    def centre(self) -> tuple[float, float]:
        return self.x + self.w / 2.0, self.y + self.h / 2.0


class Faces(Message):
    """The faces of a frame (paper 000 assumes one person: at most one tracked face)."""

    type_name: ClassVar[str] = "motion.Faces"
    faces: list[Face] = Field(default_factory=list)


class SkinBlob(BaseModel):
    """A connected region of skin-coloured pixels outside the face.

    ``x, y`` is the centroid; ``ends`` are the two ends of the blob's principal axis (a forearm with
    its hand is an elongated blob whose hand lies at one end); ``box`` is ``(x, y, w, h)``; ``score``
    is the mean skin likelihood over the blob.
    """

    model_config = ConfigDict(extra="forbid")
    x: float
    y: float
    area: float
    box: tuple[float, float, float, float]
    ends: tuple[tuple[float, float], tuple[float, float]]
    score: float


class SkinBlobs(Message):
    """Skin-coloured blobs of a frame, the face excluded, largest first."""

    type_name: ClassVar[str] = "motion.SkinBlobs"
    blobs: list[SkinBlob] = Field(default_factory=list)
