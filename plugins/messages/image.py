"""Images between nodes: decoded arrays in memory, compressed images in recordings."""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np

from workbench.foxglove import CompressedImage, Time
from workbench.messages import ArrayOf, Message


def _encode(image: np.ndarray, fmt: str) -> bytes:
    params = [cv2.IMWRITE_JPEG_QUALITY, 90] if fmt == "jpeg" else []
    ok, buf = cv2.imencode(".jpg" if fmt == "jpeg" else ".png", image, params)
    if not ok:
        raise ValueError(f"cannot encode a {image.shape} image as {fmt}")
    return buf.tobytes()


def _decode(record: CompressedImage, flags: int) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(record.data, np.uint8), flags)
    if image is None:
        raise ValueError(f"cannot decode a {record.format} image")
    return image


class RecordedAsImage(Message):
    """Base of image-like messages, recorded as a ``foxglove.CompressedImage`` (``record_format``)."""

    record_format: ClassVar[str] = "png"
    decode_flags: ClassVar[int] = cv2.IMREAD_GRAYSCALE

    def pixels(self) -> np.ndarray:
        """The 8-bit image written to the recording."""
        raise NotImplementedError

    @classmethod
    def from_pixels(cls, frame: int, pixels: np.ndarray) -> RecordedAsImage:
        """Rebuild the message from the decoded 8-bit image."""
        raise NotImplementedError

    @classmethod
    def record_type(cls) -> type[Message]:
        return CompressedImage

    def to_record(self, time_ns: int) -> Message:
        return CompressedImage(
            frame=self.frame, timestamp=Time.from_ns(time_ns), frame_id="camera",
            data=_encode(self.pixels(), self.record_format), format=self.record_format,
        )

    @classmethod
    def from_record(cls, record: Message) -> RecordedAsImage:  # type: ignore[override]
        assert isinstance(record, CompressedImage)
        return cls.from_pixels(record.frame, _decode(record, cls.decode_flags))


class Frame(RecordedAsImage):
    """A video frame: ``image`` is H×W×3 uint8 BGR. Recorded as a JPEG ``foxglove.CompressedImage``."""

    type_name: ClassVar[str] = "motion.Frame"
    record_format: ClassVar[str] = "jpeg"
    decode_flags: ClassVar[int] = cv2.IMREAD_COLOR
    image: ArrayOf("uint8", shape="H×W×3 BGR")  # type: ignore[valid-type]

    def pixels(self) -> np.ndarray:
        return self.image

    @classmethod
    def from_pixels(cls, frame: int, pixels: np.ndarray) -> Frame:
        return cls(frame=frame, image=pixels)


class Mask(RecordedAsImage):
    """A binary mask: ``mask`` is H×W uint8 in {0, 1}. Recorded losslessly as PNG."""

    type_name: ClassVar[str] = "motion.Mask"
    mask: ArrayOf("uint8", shape="H×W, values 0/1")  # type: ignore[valid-type]

    def pixels(self) -> np.ndarray:
        return self.mask * np.uint8(255)

    @classmethod
    def from_pixels(cls, frame: int, pixels: np.ndarray) -> Mask:
        return cls(frame=frame, mask=(pixels > 127).astype(np.uint8))


class ScoreMap(RecordedAsImage):
    """A per-pixel score in [0, 1] (e.g. skin likelihood): H×W float32. Recorded as 8-bit PNG."""

    type_name: ClassVar[str] = "motion.ScoreMap"
    score: ArrayOf("float32", shape="H×W, values in [0, 1]")  # type: ignore[valid-type]

    def pixels(self) -> np.ndarray:
        return np.clip(np.rint(self.score * 255.0), 0, 255).astype(np.uint8)

    @classmethod
    def from_pixels(cls, frame: int, pixels: np.ndarray) -> ScoreMap:
        return cls(frame=frame, score=pixels.astype(np.float32) / 255.0)
