"""Source nodes that decode images with OpenCV and emit :class:`Frame` messages.

A missing, empty or undecodable input is an :class:`InputError` naming the path (exit 2); a video
that breaks half-way ends the stream with a warning and keeps the frames read before the break.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from plugins.messages import Frame
from workbench import InputError, Kind, Node, Output
from workbench.recording import Recording

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


class FramingParams(BaseModel):
    """Which frames to take and at what size."""

    model_config = ConfigDict(extra="forbid")
    path: str = Field(description="the file or folder to read")
    size: str | None = Field(None, description="resize to WxH, e.g. 320x240")
    start: int = Field(0, ge=0, description="first frame index to take")
    stop: int | None = Field(None, ge=1, description="frame index to stop before")
    stride: int = Field(1, ge=1, description="take every n-th frame")
    fps: float | None = Field(None, gt=0, description="frame rate, when the file does not say")

    @field_validator("size")
    @classmethod
    def _size(cls, value: str | None) -> str | None:
        if value is not None:
            parse_size(value)
        return value


def parse_size(text: str) -> tuple[int, int]:
    """``'320x240'`` -> ``(320, 240)``; both positive."""
    width, sep, height = text.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit() or int(width) < 1 or int(height) < 1:
        raise ValueError(f"size must be WxH with positive integers, e.g. 320x240, got '{text}'")
    return int(width), int(height)


def _selected(index: int, params: FramingParams) -> bool:
    return index >= params.start and (index - params.start) % params.stride == 0


def _fit(image: np.ndarray, params: FramingParams, where: str) -> np.ndarray:
    if image.ndim < 2 or image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(f"{where}: zero-size frame")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    elif image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if params.size:
        width, height = parse_size(params.size)
        if image.shape[1] != width or image.shape[0] != height:
            image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(image)


class VideoFileSource(Node):
    """Frames of a video file (anything OpenCV decodes)."""

    name: ClassVar[str] = "video.file"
    kind: ClassVar[Kind] = Kind.SOURCE
    outputs = {"image": Output(Frame, "the decoded frame, BGR")}
    Params = FramingParams

    def __init__(self, params: FramingParams, context) -> None:  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        path = Path(params.path)
        if not path.is_file():
            raise InputError(f"cannot open video '{path}': no such file")
        if path.stat().st_size == 0:
            raise InputError(f"cannot open video '{path}': the file is empty")
        self.capture = cv2.VideoCapture(str(path))
        if not self.capture.isOpened():
            raise InputError(f"cannot open video '{path}': not a video OpenCV can decode")
        ok, first = self.capture.read()
        if not ok or first is None:
            self.capture.release()
            raise InputError(f"cannot open video '{path}': no frame could be decoded")
        self.first = first
        self.path = path
        self.expected = int(self.capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.fps = params.fps or float(self.capture.get(cv2.CAP_PROP_FPS) or 0) or 30.0

    def length(self) -> int | None:
        if self.expected <= 0:
            return None
        stop = min(self.expected, self.params.stop or self.expected)
        return max(0, (stop - self.params.start + self.params.stride - 1) // self.params.stride)

    def frames(self) -> Iterator[tuple[int, dict[str, Frame]]]:
        params: FramingParams = self.params
        index, image = 0, self.first
        while image is not None:
            if params.stop is not None and index >= params.stop:
                return
            if _selected(index, params):
                frame = _fit(image, params, f"video '{self.path}' frame {index}")
                yield int(index * 1e9 / self.fps), {"image": Frame(image=frame)}
            index += 1
            ok, image = self.capture.read()
            if not ok:
                image = None
        if self.expected and index < self.expected and (params.stop is None or index < params.stop):
            self.context.warn(
                f"video '{self.path}' ended at frame {index} of {self.expected}; keeping the frames read"
            )

    def close(self) -> None:
        self.capture.release()


class ImageFolderSource(Node):
    """Frames from the image files of a folder, in file-name order."""

    name: ClassVar[str] = "video.images"
    kind: ClassVar[Kind] = Kind.SOURCE
    outputs = {"image": Output(Frame)}
    Params = FramingParams

    def __init__(self, params: FramingParams, context) -> None:  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        folder = Path(params.path)
        if not folder.is_dir():
            raise InputError(f"cannot read images from '{folder}': no such folder")
        self.files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise InputError(f"cannot read images from '{folder}': it holds no image files")
        self.fps = params.fps or 30.0

    def length(self) -> int | None:
        stop = min(len(self.files), self.params.stop or len(self.files))
        return max(0, (stop - self.params.start + self.params.stride - 1) // self.params.stride)

    def frames(self) -> Iterator[tuple[int, dict[str, Frame]]]:
        params: FramingParams = self.params
        for index, file in enumerate(self.files[: params.stop]):
            if not _selected(index, params):
                continue
            image = cv2.imread(str(file), cv2.IMREAD_COLOR)
            if image is None:
                self.context.warn(f"image '{file}' cannot be decoded; the stream ends before it")
                return
            yield int(index * 1e9 / self.fps), {"image": Frame(image=_fit(image, params, f"image '{file}'"))}


class RecordingImageParams(FramingParams):
    topic: str = Field(description="the image channel, e.g. /source/image")


class RecordingImageSource(Node):
    """Frames from an image channel of an MCAP recording (``foxglove.CompressedImage``)."""

    name: ClassVar[str] = "video.recording"
    kind: ClassVar[Kind] = Kind.SOURCE
    outputs = {"image": Output(Frame)}
    Params = RecordingImageParams

    def __init__(self, params: RecordingImageParams, context) -> None:  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        self.recording = Recording(Path(params.path))
        topics = self.recording.topics()
        if params.topic not in topics:
            known = ", ".join(t for t, s in topics.items() if s == "foxglove.CompressedImage") or "none"
            raise InputError(f"recording '{params.path}' has no channel '{params.topic}' (image channels: {known})")

    def length(self) -> int | None:
        return self.recording.counts().get(self.params.topic)

    def frames(self) -> Iterator[tuple[int, dict[str, Frame]]]:
        params: RecordingImageParams = self.params
        for index, (_, time_ns, record) in enumerate(self.recording.messages([params.topic])):
            if params.stop is not None and index >= params.stop:
                return
            if _selected(index, params):
                frame = Frame.from_record(record)
                yield time_ns, {"image": Frame(image=_fit(frame.image, params, f"'{params.path}' frame {index}"))}
