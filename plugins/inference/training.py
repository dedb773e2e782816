"""Training the per-view priors: from true joint pairs, or by the paper's feedback (Eqs. 9-11)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from plugins.inference.model import FrameEvidence, Inference, infer_arms
from plugins.inference.priors import (
    ARM_PAIRS,
    ArmPriors,
    PersonFrame,
    PriorGrid,
    check_training_clips,
    histogram_priors,
    punish_invalid_pairs,
    valid_configuration,
)

TRUTH_JOINTS = ("shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r")


@dataclass
class TrainingFrame:
    """One training frame: the true pixel positions of the arm joints, the person frame they are
    normalised in, and (for feedback learning) the frame's evidence from recorded candidates."""

    clip: str
    truth: dict[str, np.ndarray]
    person: PersonFrame
    evidence: FrameEvidence | None = None


def truth_person_frame(
    shoulders_px: Mapping[str, np.ndarray], shoulders_camera: Mapping[str, np.ndarray], focal_px: float
) -> PersonFrame:
    """The person frame of true shoulders: origin at their image midpoint, unit the true 3D
    shoulder width projected at their mean depth (``f · |S_l − S_r| / Z``), which does not shrink
    when the person turns sideways."""
    left, right = np.asarray(shoulders_camera["l"], float), np.asarray(shoulders_camera["r"], float)
    depth = (left[2] + right[2]) / 2.0
    if depth <= 0:
        raise ValueError("the shoulders are behind the camera")
    origin = (np.asarray(shoulders_px["l"], float) + np.asarray(shoulders_px["r"], float)) / 2.0
    return PersonFrame(origin=origin, unit=float(focal_px * np.linalg.norm(left - right) / depth))


def train_from_truth(
    frames: Sequence[TrainingFrame],
    view: str,
    *,
    grid: PriorGrid | None = None,
    smoothing: float = 1.0,
    floor: float = 1e-3,
) -> ArmPriors:
    """Priors of ``view`` as smoothed histograms of the true joint pairs (:func:`histogram_priors`)."""
    grid = grid or PriorGrid()
    clips = check_training_clips(sorted({f.clip for f in frames}))
    if not frames:
        raise ValueError("no training frames")
    positions = {
        name: np.array([f.person.normalise(f.truth[name]) for f in frames]) for name in TRUTH_JOINTS
    }
    tables = histogram_priors(positions, grid, smoothing=smoothing, floor=floor)
    return ArmPriors(
        view=view, grid=grid, tables=tables, method="truth", training_clips=clips,
        details={"frames": len(frames), "smoothing": smoothing, "floor": floor},
    )


def train_by_feedback(
    frames: Sequence[TrainingFrame],
    view: str,
    *,
    grid: PriorGrid | None = None,
    factor: float = 2.0,
    epochs: int = 3,
    tolerance: float = 0.5,
    inference: Inference = "marginal",
) -> ArmPriors:
    """Priors of ``view`` learned as Gao & Shi's §2.2 describes.

    Start from ``P_ij = 1/N_s²`` (Eq. 9); label every training frame with the current priors; every
    estimated pair that is not a valid body configuration (a joint farther than ``tolerance`` × the
    true upper-arm length from the truth) divides its cell by ``factor`` (Eq. 10); renormalise
    (Eq. 11). Each of ``epochs`` passes labels with the priors the previous pass left.
    """
    labelled = [f for f in frames if f.evidence is not None]
    if not labelled:
        raise ValueError("feedback learning needs frames with recorded candidates and energy")
    clips = check_training_clips(sorted({f.clip for f in labelled}))
    priors = ArmPriors.uniform(view, grid)
    history = []
    for _ in range(epochs):
        estimates = [infer_arms([f.evidence], {view: priors}, inference=inference) for f in labelled]
        invalid_total = 0
        tables = {}
        for first, second in ARM_PAIRS:
            side = first[-1]
            upper = np.array(
                [np.linalg.norm(f.truth[f"shoulder_{side}"] - f.truth[f"elbow_{side}"]) for f in labelled]
            )
            estimated = [np.array([e.joints[name] for e in estimates]) for name in (first, second)]
            truth = [np.array([f.truth[name] for f in labelled]) for name in (first, second)]
            valid = valid_configuration(estimated, truth, tolerance * upper)
            invalid_total += int(np.count_nonzero(~valid))
            # The cells punished are those the labelling looked up: its own person frame.
            normalised = [
                np.array([f.evidence.person.normalise(p) for f, p in zip(labelled, est, strict=True)])
                for est in estimated
            ]
            tables[(first, second)] = punish_invalid_pairs(
                priors.tables[(first, second)], normalised[0], normalised[1], valid, priors.grid, factor
            )
        priors = ArmPriors(view=view, grid=priors.grid, tables=tables, method="feedback")
        history.append(invalid_total)
    priors.training_clips = clips
    priors.details = {
        "frames": len(labelled), "factor": factor, "epochs": epochs, "tolerance": tolerance,
        "invalid_pairs_per_epoch": history, "evidence": asdict(labelled[0].evidence.params),
    }
    return priors

