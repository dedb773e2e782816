"""``workbench dataset``: render clips to video + truth recordings, and contact sheets of them."""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from plugins.dataset.render import render_clip
from plugins.dataset.source import load_motion
from plugins.dataset.truth import TRUTH_TOPICS, truth_messages
from plugins.messages import JOINTS, Action, Camera, Pose2D, Pose3D, ViewLabel
from plugins.mocap import Motion, clip_names, load_clip
from workbench import Command, InputError

BONES: tuple[tuple[str, str], ...] = (
    ("head", "neck"), ("neck", "shoulder_l"), ("neck", "shoulder_r"),
    ("shoulder_l", "elbow_l"), ("elbow_l", "wrist_l"), ("shoulder_r", "elbow_r"),
    ("elbow_r", "wrist_r"), ("neck", "pelvis"), ("pelvis", "hip_l"), ("pelvis", "hip_r"),
    ("hip_l", "knee_l"), ("knee_l", "ankle_l"), ("hip_r", "knee_r"), ("knee_r", "ankle_r"),
)
"""Pairs of joints drawn as the skeleton."""

TRUTH_TYPES = {t.type_name: t for t in (Pose2D, Pose3D, Action, ViewLabel, Camera)}


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size '{text}' is not WxH (e.g. 320x240)") from None
    if width < 16 or height < 16:
        raise argparse.ArgumentTypeError(f"size '{text}' is too small")
    return width, height


def render_to_directory(out: Path, motion: Motion, **options: object) -> int:
    """Render ``motion`` to ``out/video.mp4`` and ``out/truth.mcap``; return the frame count.

    ``options`` are :func:`~plugins.dataset.render.render_clip`'s. Video and truth hold the same
    frames: one video frame and one message per truth topic per rendered frame.
    """
    from workbench.recording import Recorder

    out.mkdir(parents=True, exist_ok=True)
    fps = float(options.get("fps") or motion.fps)  # type: ignore[arg-type]
    writer: cv2.VideoWriter | None = None
    count = 0
    try:
        with Recorder(out / "truth.mcap", metadata={"dataset": {"clip": motion.name}}) as recorder:
            for rendered in render_clip(motion, **options):  # type: ignore[arg-type]
                if writer is None:
                    height, width = rendered.image.shape[:2]
                    writer = cv2.VideoWriter(
                        str(out / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height)
                    )
                    if not writer.isOpened():
                        raise InputError(f"cannot write video '{out / 'video.mp4'}'")
                writer.write(rendered.image)
                messages = truth_messages(rendered)
                for port, topic in TRUTH_TOPICS.items():
                    recorder.write(topic, messages[port], rendered.time_ns)
                count += 1
    finally:
        if writer is not None:
            writer.release()
    return count


def read_truth(path: Path) -> dict[str, list]:
    """The ``/truth/*`` messages of a truth recording, by port, in frame order."""
    from workbench.recording import Recording

    by_port: dict[str, list] = {port: [] for port in TRUTH_TOPICS}
    topic_port = {topic: port for port, topic in TRUTH_TOPICS.items()}
    with Recording(path, types=TRUTH_TYPES) as recording:
        for topic, _, message in recording.messages(list(TRUTH_TOPICS.values())):
            by_port[topic_port[topic]].append(message)
    return by_port


def draw_skeleton(image: np.ndarray, pose: Pose2D) -> np.ndarray:
    """``image`` with each person's truth skeleton drawn: visible joints filled, hidden hollow."""
    out = image.copy()
    scale = max(1, image.shape[0] // 240)
    for person in pose.people:
        joints = person.joints
        for a, b in BONES:
            if a in joints and b in joints:
                pa = (int(round(joints[a].x)), int(round(joints[a].y)))
                pb = (int(round(joints[b].x)), int(round(joints[b].y)))
                cv2.line(out, pa, pb, (40, 220, 255), scale, cv2.LINE_AA)
        for name in JOINTS:
            if name in joints:
                centre = (int(round(joints[name].x)), int(round(joints[name].y)))
                colour = (60, 200, 60) if name.endswith("_l") else (60, 60, 230)
                cv2.circle(out, centre, 2 * scale, colour, -1 if joints[name].visible else 1)
    return out


def contact_sheet(directory: Path, *, tiles: int = 8, columns: int = 4) -> np.ndarray:
    """A grid of ``tiles`` evenly spaced frames of a rendered clip with its truth skeleton."""
    truth = read_truth(directory / "truth.mcap")
    capture = cv2.VideoCapture(str(directory / "video.mp4"))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(image)
    capture.release()
    if not frames:
        raise InputError(f"cannot read video '{directory / 'video.mp4'}'")
    if len(frames) != len(truth["pose2d"]):
        raise InputError(
            f"'{directory}': video has {len(frames)} frames but the truth {len(truth['pose2d'])}"
        )
    picks = np.linspace(0, len(frames) - 1, min(tiles, len(frames))).round().astype(int)
    images = []
    for index in picks:
        tile = draw_skeleton(frames[index], truth["pose2d"][index])
        label = f"{index} {truth['action'][index].people[0].label} {truth['view'][index].view}"
        cv2.putText(tile, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (20, 20, 20), 1, cv2.LINE_AA)
        images.append(tile)
    while len(images) % columns:
        images.append(np.full_like(images[0], 255))
    rows = [np.hstack(images[i : i + columns]) for i in range(0, len(images), columns)]
    return np.vstack(rows)


class DatasetCommand(Command):
    name = "dataset"
    help = "render mocap clips to video with exact truth; contact sheets of rendered clips"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        sub = parser.add_subparsers(dest="dataset_command", required=True)
        render = sub.add_parser("render", help="render a clip to DIR/video.mp4 + DIR/truth.mcap")
        render.add_argument("--clip", required=True, help="clip name or motion file (.txt, .bvh, .amc)")
        render.add_argument("--view", default="front", help="front, left, right or degrees")
        render.add_argument("--frames", type=int, help="number of frames (default: the clip's)")
        render.add_argument("--size", type=_size, default=(320, 240), help="WxH (default 320x240)")
        render.add_argument("--elevation", type=float, default=8.0, help="degrees (default 8)")
        render.add_argument("--distance", type=float, default=3.5, help="least metres (default 3.5)")
        render.add_argument("--fov", type=float, default=45.0, help="vertical degrees (default 45)")
        render.add_argument("--fps", type=float, help="resample the clip to this frame rate")
        render.add_argument("--follow", action="store_true", help="camera follows the root")
        render.add_argument("--noise", type=float, default=0.0, help="pixel noise, grey levels")
        render.add_argument("--texture", action="store_true", help="textured floor and backdrop")
        render.add_argument("--distractor", action="store_true", help="a moving skin-coloured ball")
        render.add_argument("--second-person", help="clip of a second person")
        render.add_argument("--seed", type=int, default=0)
        render.add_argument("--framing", choices=("full", "upper"), default="full",
                            help="frame the whole body (default) or the upper body only")
        render.add_argument("--out", required=True, type=Path, help="output directory")
        sheet = sub.add_parser("sheet", help="contact sheet of a rendered clip with its truth")
        sheet.add_argument("directory", type=Path, help="a directory written by `dataset render`")
        sheet.add_argument("--out", type=Path, help="PNG to write (default DIR/sheet.png)")
        sheet.add_argument("--tiles", type=int, default=8)
        sub.add_parser("clips", help="list the clip names and their actions")

    def run(self, args: argparse.Namespace) -> int:
        if args.dataset_command == "clips":
            for name in clip_names():
                print(f"{name}\t{load_clip(name).action}")
            return 0
        if args.dataset_command == "sheet":
            if not (args.directory / "truth.mcap").is_file():
                raise InputError(f"'{args.directory}' holds no truth.mcap (run `dataset render`)")
            out = args.out or args.directory / "sheet.png"
            cv2.imwrite(str(out), contact_sheet(args.directory, tiles=args.tiles))
            print(out)
            return 0
        if args.frames is not None and args.frames < 1:
            raise InputError("--frames must be at least 1")
        second = load_motion(args.second_person) if args.second_person else None
        try:
            count = render_to_directory(
                args.out,
                load_motion(args.clip),
                view=args.view,
                size=args.size,
                frames=args.frames,
                elevation=args.elevation,
                distance=args.distance,
                fov=args.fov,
                fps=args.fps,
                follow=args.follow,
                noise=args.noise,
                texture=args.texture,
                distractor=args.distractor,
                second_person=second,
                seed=args.seed,
                framing=args.framing,
            )
        except ValueError as error:
            raise InputError(f"cannot render clip '{args.clip}': {error}") from error
        print(f"{count} frames -> {args.out / 'video.mp4'}, {args.out / 'truth.mcap'}")
        return 0
