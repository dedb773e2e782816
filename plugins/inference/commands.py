"""``workbench train priors``: learn a view's prior tables from truth (and candidate) recordings."""

from __future__ import annotations

import argparse
import itertools
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from plugins.inference.model import EvidenceParams, frame_evidence
from plugins.inference.nodes import observation_from_messages
from plugins.inference.priors import VIEWS, PriorGrid
from plugins.inference.training import (
    TRUTH_JOINTS,
    TrainingFrame,
    calibrate_evidence,
    in_girdle_frame,
    select_smoothing,
    train_by_feedback,
    train_from_truth,
    truth_person_frame,
    with_evidence_params,
)
from plugins.messages import Camera, Candidates, Mask, Pose2D, Pose3D, ViewLabel
from workbench import Command, InputError, Message
from workbench.foxglove import CompressedImage
from workbench.recording import Recording, default_types

_TYPES: dict[str, type[Message]] = {
    **default_types(),
    **{t.type_name: t for t in (Camera, Candidates, Pose2D, Pose3D, ViewLabel)},
}


def _by_frame(recording: Recording, topic: str) -> dict[int, Message]:
    return {message.frame: message for _, _, message in recording.messages([topic])}


def read_truth_frames(path: Path, view: str) -> tuple[str, dict[int, TrainingFrame]]:
    """The clip name and the training frames of a truth recording whose view is ``view`` (all
    frames when the recording has no ``/truth/view``)."""
    with Recording(path, types=_TYPES) as recording:
        clip = recording.metadata.get("dataset", {}).get("clip")
        if not clip:
            raise InputError(f"{path} names no clip (no 'dataset' metadata); is it a truth recording?")
        topics = recording.topics()
        for needed in ("/truth/pose2d", "/truth/pose3d", "/truth/camera"):
            if needed not in topics:
                raise InputError(f"{path} has no {needed} topic")
        poses2d = _by_frame(recording, "/truth/pose2d")
        poses3d = _by_frame(recording, "/truth/pose3d")
        cameras = _by_frame(recording, "/truth/camera")
        views = _by_frame(recording, "/truth/view") if "/truth/view" in topics else {}
    frames = {}
    for index, pose2d in poses2d.items():
        if views and views[index].view != view:
            continue
        if not pose2d.people or index not in poses3d or not poses3d[index].people:
            continue
        joints2d, joints3d = pose2d.people[0].joints, poses3d[index].people[0].joints
        if any(name not in joints2d for name in TRUTH_JOINTS) or any(
            f"shoulder_{s}" not in joints3d for s in "lr"
        ):
            continue
        truth = {name: np.array([joints2d[name].x, joints2d[name].y]) for name in TRUTH_JOINTS}
        shoulders_3d = {
            s: np.array([joints3d[f"shoulder_{s}"].x, joints3d[f"shoulder_{s}"].y,
                         joints3d[f"shoulder_{s}"].z])
            for s in "lr"
        }
        camera = cameras.get(index) or next(iter(cameras.values()))
        person = truth_person_frame(
            {s: truth[f"shoulder_{s}"] for s in "lr"}, shoulders_3d, camera.fx  # type: ignore[attr-defined]
        )
        frames[index] = TrainingFrame(clip=clip, truth=truth, person=person)
    return clip, frames


def attach_evidence(
    path: Path, frames: dict[int, TrainingFrame], params: EvidenceParams,
    candidates_topic: str | None, energy_topic: str | None,
) -> int:
    """Compute, for the frames of a run recording that match ``frames``, the evidence of their
    recorded candidates and motion energy; returns how many frames got evidence."""
    with Recording(path, types=_TYPES) as recording:
        topics = recording.topics()
        if candidates_topic is None:
            named = [t for t, schema in topics.items() if schema == Candidates.type_name]
            if len(named) != 1:
                raise InputError(f"{path} has {len(named)} candidate topics; name one with --candidates-topic")
            candidates_topic = named[0]
        if energy_topic is None:
            named = [t for t in topics if t.endswith("/energy")]
            if len(named) != 1:
                raise InputError(f"{path} has {len(named)} '*/energy' topics; name one with --energy-topic")
            energy_topic = named[0]
        for topic in (candidates_topic, energy_topic):
            if topic not in topics:
                raise InputError(f"{path} has no topic {topic}")
        candidates = _by_frame(recording, candidates_topic)
        energy = _by_frame(recording, energy_topic)
    count = 0
    for index, frame in frames.items():
        if index not in candidates or index not in energy:
            continue
        mask = energy[index]
        if isinstance(mask, CompressedImage):
            mask = Mask.from_record(mask)
        observation = observation_from_messages(candidates[index], mask)  # type: ignore[arg-type]
        if observation is not None:
            frame.evidence = frame_evidence(observation, params)
            count += 1
    return count


class TrainCommand(Command):
    name = "train"
    help = "train models from recordings (prior tables of the Markov-network inference)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        sub = parser.add_subparsers(dest="train_command", required=True)
        priors = sub.add_parser("priors", help="learn P_ij of one view from truth recordings")
        priors.add_argument("--truth", type=Path, action="append", required=True,
                            help="truth recording of a training clip (repeat for several)")
        priors.add_argument("--runs", type=Path, nargs="*", default=[],
                            help="run recordings with candidates + energy, one per --truth, same order")
        priors.add_argument("--view", choices=VIEWS, required=True)
        priors.add_argument("--method", choices=("truth", "feedback"), default="truth")
        priors.add_argument("--out", type=Path, required=True, help="table file to write (.npz)")
        priors.add_argument("--step", type=float, default=PriorGrid.step, help="grid step, shoulder widths")
        priors.add_argument("--person-frame", choices=("girdle", "truth"),
                            help="truth: normalise the true joints by the recorded girdle (the frame "
                                 "inference uses; default with --runs) or by the true shoulders")
        priors.add_argument("--girdle-tolerance", type=float, default=0.5,
                            help="girdle frame: keep frames whose girdle is within this × the true "
                                 "upper arm of both true shoulders (negative: keep all)")
        priors.add_argument("--smoothing", type=float, nargs="+", default=[1.0],
                            help="truth: blur, grid steps; several: chosen by leave-one-clip-out")
        priors.add_argument("--floor", type=float, nargs="+", default=[1e-3],
                            help="truth: uniform share; several: chosen by leave-one-clip-out")
        priors.add_argument("--length-mix", type=float, nargs="+", default=[0.0],
                            help="truth: share of the limb-length model; several: leave-one-clip-out")
        priors.add_argument("--calibrate", action="store_true",
                            help="fit Eq. 5's C and offset to the runs' candidate limbs (needs --runs)")
        priors.add_argument("--limb-width", type=float, nargs="+", default=[EvidenceParams.limb_width],
                            help="limb width, shoulder widths; several with --calibrate: best fit wins")
        priors.add_argument("--logistic-scale", type=float, default=EvidenceParams.logistic_scale,
                            help="Eq. 5's C when not calibrating, motion pixels / unit²")
        priors.add_argument("--logistic-offset", type=float, default=EvidenceParams.logistic_offset,
                            help="Eq. 5's offset when not calibrating, motion pixels / unit²")
        priors.add_argument("--factor", type=float, default=2.0, help="feedback: the divisor T > 1")
        priors.add_argument("--epochs", type=int, default=3, help="feedback: labelling passes")
        priors.add_argument("--candidates-topic", help="topic of the runs' candidates")
        priors.add_argument("--energy-topic", help="topic of the runs' motion energy")

    def run(self, args: argparse.Namespace) -> int:
        grid = PriorGrid(step=args.step)
        person_frame = args.person_frame or ("girdle" if args.runs else "truth")
        needs_runs = args.method == "feedback" or args.calibrate or person_frame == "girdle"
        if (needs_runs or args.runs) and len(args.runs) != len(args.truth):
            raise InputError(
                f"--method {args.method} with --person-frame {person_frame}"
                f"{' and --calibrate' if args.calibrate else ''} needs one --runs recording per "
                f"--truth ({len(args.truth)}), got {len(args.runs)}"
            )
        params = EvidenceParams(limb_width=args.limb_width[0], logistic_scale=args.logistic_scale,
                                logistic_offset=args.logistic_offset)
        frames: list[TrainingFrame] = []
        for index, truth_path in enumerate(args.truth):
            _, clip_frames = read_truth_frames(truth_path, args.view)
            if args.runs:
                attach_evidence(args.runs[index], clip_frames, params,
                                args.candidates_topic, args.energy_topic)
            frames.extend(clip_frames.values())
        if person_frame == "girdle":
            frames = in_girdle_frame(
                frames, args.girdle_tolerance if args.girdle_tolerance >= 0 else None
            )
        if not frames:
            raise InputError(f"the recordings hold no frame of view '{args.view}'"
                             + (" with a girdle near the truth" if person_frame == "girdle" else ""))
        details: dict[str, object] = {"person_frame": person_frame}
        if person_frame == "girdle":
            details["girdle_tolerance"] = args.girdle_tolerance
        try:
            if args.calibrate:
                params, fits = calibrate_evidence(frames, params, args.limb_width)
                frames = with_evidence_params(frames, params)
                details["calibration"] = fits
            if args.runs:
                details["evidence"] = asdict(params)
            if args.method == "truth":
                settings = list(itertools.product(args.smoothing, args.floor, args.length_mix))
                if len(settings) > 1:
                    (smoothing, floor, length_mix), table = select_smoothing(
                        frames, args.view, settings, grid=grid
                    )
                    details["leave_one_clip_out"] = table
                else:
                    smoothing, floor, length_mix = settings[0]
                priors = train_from_truth(frames, args.view, grid=grid, smoothing=smoothing,
                                          floor=floor, length_mix=length_mix)
            else:
                priors = train_by_feedback(
                    frames, args.view, grid=grid, factor=args.factor, epochs=args.epochs
                )
        except ValueError as error:
            raise InputError(str(error)) from error
        priors.details = {**priors.details, **details}
        args.out.parent.mkdir(parents=True, exist_ok=True)
        priors.save(args.out)
        print(json.dumps({"out": str(args.out), "view": args.view, "method": args.method,
                          "clips": priors.training_clips, "frames": priors.details.get("frames"),
                          **details}))
        return 0
