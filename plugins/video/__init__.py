"""Video sources: a video file, a folder of images, or a recording's image channel."""

from __future__ import annotations

from plugins.video.sources import ImageFolderSource, RecordingImageSource, VideoFileSource
from workbench import hookimpl


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    for node_type in (VideoFileSource, ImageFolderSource, RecordingImageSource):
        register(node_type)
