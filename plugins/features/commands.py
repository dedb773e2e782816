"""``workbench features overlays RUN.mcap --out DIR``: PNGs of a run's overlays over its frames."""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np

from plugins.features.overlay import draw_annotations
from workbench import Command, InputError
from workbench.foxglove import CompressedImage, ImageAnnotations
from workbench.recording import Recording


def overlay_images(
    path: Path, image_topic: str | None = None, every: int = 1, scale: int = 2
) -> dict[int, np.ndarray]:
    """Per frame of a recording, its video frame with every ``ImageAnnotations`` channel painted.

    The image channel is ``image_topic``, else the first JPEG ``CompressedImage`` channel (masks
    and score maps are PNG).
    """
    types = {CompressedImage.type_name: CompressedImage, ImageAnnotations.type_name: ImageAnnotations}
    with Recording(path, types=types) as recording:
        topics = recording.topics()
        annotation_topics = [t for t, schema in topics.items() if schema == ImageAnnotations.type_name]
        if not annotation_topics:
            raise InputError(f"'{path}' has no foxglove.ImageAnnotations channel to draw")
        images: dict[int, np.ndarray] = {}
        overlays: dict[int, list[ImageAnnotations]] = defaultdict(list)
        for topic, _, message in recording.messages():
            if message.frame % every:
                continue
            if isinstance(message, ImageAnnotations) and topic in annotation_topics:
                overlays[message.frame].append(message)
            elif isinstance(message, CompressedImage) and (
                topic == image_topic if image_topic else message.format == "jpeg"
            ):
                if image_topic is None:
                    image_topic = topic
                images[message.frame] = cv2.imdecode(np.frombuffer(message.data, np.uint8), cv2.IMREAD_COLOR)
    if not images:
        raise InputError(f"'{path}' has no JPEG image channel{f' {image_topic}' if image_topic else ''}")
    painted = {}
    for frame, image in sorted(images.items()):
        image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        for overlay in overlays.get(frame, []):
            image = draw_annotations(image, overlay, scale)
        painted[frame] = image
    return painted


class FeaturesCommand(Command):
    name = "features"
    help = "look at what the features found: PNG overlays of a recorded run"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        sub = parser.add_subparsers(dest="features_command", required=True)
        overlays = sub.add_parser("overlays", help="write DIR/NNNN.png: frames with their overlays")
        overlays.add_argument("recording", type=Path, help="a run recorded with --record")
        overlays.add_argument("--out", required=True, type=Path, help="output directory")
        overlays.add_argument("--image", help="image topic (default: the first JPEG channel)")
        overlays.add_argument("--every", type=int, default=1, help="every n-th frame")
        overlays.add_argument("--scale", type=int, default=2, help="enlarge the frames (default 2)")

    def run(self, args: argparse.Namespace) -> int:
        if not args.recording.is_file():
            raise InputError(f"'{args.recording}' is not a file")
        if args.every < 1 or args.scale < 1:
            raise InputError("--every and --scale must be at least 1")
        painted = overlay_images(args.recording, args.image, args.every, args.scale)
        args.out.mkdir(parents=True, exist_ok=True)
        for frame, image in painted.items():
            cv2.imwrite(str(args.out / f"{frame:04d}.png"), image)
        print(f"{len(painted)} frames -> {args.out}")
        return 0
