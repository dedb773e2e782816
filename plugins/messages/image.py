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


class Frame(Message):
    """A video frame: ``image`` is H×W×3 uint8 BGR. Recorded as a JPEG ``foxglove.CompressedImage``."""

    type_name: ClassVar[str] = "motion.Frame"
    image: ArrayOf("uint8", shape="H×W×3 BGR")  # type: ignore[valid-type]

    @classmethod
    def record_type(cls) -> type[Message]:
        return CompressedImage

    def to_record(self, time_ns: int) -> Message:
        return CompressedImage(
            frame=self.frame, timestamp=Time.from_ns(time_ns), frame_id="camera",
            data=_encode(self.image, "jpeg"), format="jpeg",
        )

    @classmethod
    def from_record(cls, record: Message) -> Frame:
        assert isinstance(record, CompressedImage)
        return cls(frame=record.frame, image=_decode(record, cv2.IMREAD_COLOR))


class Mask(Message):
    """A binary mask: ``mask`` is H×W uint8 in {0, 1}. Recorded losslessly as PNG."""

    type_name: ClassVar[str] = "motion.Mask"
    mask: ArrayOf("uint8", shape="H×W, values 0/1")  # type: ignore[valid-type]

    @classmethod
    def record_type(cls) -> type[Message]:
        return CompressedImage

    def to_record(self, time_ns: int) -> Message:
        return CompressedImage(
            frame=self.frame, timestamp=Time.from_ns(time_ns), frame_id="camera",
            data=_encode(self.mask * np.uint8(255), "png"), format="png",
        )

    @classmethod
    def from_record(cls, record: Message) -> Mask:
        assert isinstance(record, CompressedImage)
        return cls(frame=record.frame, mask=(_decode(record, cv2.IMREAD_GRAYSCALE) > 127).astype(np.uint8))


class ScoreMap(Message):
    """A per-pixel score in [0, 1] (e.g. skin likelihood): H×W float32. Recorded as 8-bit PNG."""

    type_name: ClassVar[str] = "motion.ScoreMap"
    score: ArrayOf("float32", shape="H×W, values in [0, 1]")  # type: ignore[valid-type]

    @classmethod
    def record_type(cls) -> type[Message]:
        return CompressedImage

    def to_record(self, time_ns: int) -> Message:
        grey = np.clip(np.rint(self.score * 255.0), 0, 255).astype(np.uint8)
        return CompressedImage(
            frame=self.frame, timestamp=Time.from_ns(time_ns), frame_id="camera",
            data=_encode(grey, "png"), format="png",
        )

    @classmethod
    def from_record(cls, record: Message) -> ScoreMap:
        assert isinstance(record, CompressedImage)
        grey = _decode(record, cv2.IMREAD_GRAYSCALE)
        return cls(frame=record.frame, score=grey.astype(np.float32) / 255.0)
