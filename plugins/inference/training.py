"""Training the per-view priors: from true joint pairs, or by the paper's feedback (Eqs. 9-11)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np

from plugins.inference.limb_evidence import limb_pixel_counts
from plugins.inference.model import (
    SIDES,
    EvidenceParams,
    FrameEvidence,
    Inference,
    frame_evidence,
    infer_arms,
)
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
    length_mix: float = 0.0,
) -> ArmPriors:
    """Priors of ``view`` as smoothed histograms of the true joint pairs (:func:`histogram_priors`)."""
    grid = grid or PriorGrid()
    clips = check_training_clips(sorted({f.clip for f in frames}))
    if not frames:
        raise ValueError("no training frames")
    positions = {
        name: np.array([f.person.normalise(f.truth[name]) for f in frames]) for name in TRUTH_JOINTS
    }
    tables = histogram_priors(positions, grid, smoothing=smoothing, floor=floor, length_mix=length_mix)
    return ArmPriors(
        view=view, grid=grid, tables=tables, method="truth", training_clips=clips,
        details={"frames": len(frames), "smoothing": smoothing, "floor": floor,
                 "length_mix": length_mix},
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



def in_girdle_frame(
    frames: Sequence[TrainingFrame], girdle_tolerance: float | None = 0.5
) -> list[TrainingFrame]:
    """The frames with recorded evidence, their truth to be normalised by the recorded girdle.

    Inference normalises every candidate by the shoulder-girdle estimate (its origin and width), so
    priors learned from true pairs must be histogrammed in that same frame: in the true shoulders'
    frame a girdle ~0.8× too narrow inflates every normalised position 1.2–1.3× and misplaces the
    priors. A prior describes arms relative to the shoulders, so frames whose girdle missed a true
    shoulder by more than ``girdle_tolerance`` × that side's true upper arm (a face-based girdle on
    a body upside down, lying or turned away) teach it nothing and are left out (``None``: keep all).
    """
    kept = []
    for f in frames:
        if f.evidence is None:
            continue
        girdle = f.evidence.observation.shoulders
        if girdle_tolerance is not None and any(
            np.linalg.norm(girdle[s][0] - f.truth[f"shoulder_{s}"])
            > girdle_tolerance * np.linalg.norm(f.truth[f"shoulder_{s}"] - f.truth[f"elbow_{s}"])
            for s in SIDES
        ):
            continue
        kept.append(TrainingFrame(f.clip, f.truth, f.evidence.person, f.evidence))
    return kept


def limb_groups(
    frames: Sequence[TrainingFrame], params: EvidenceParams, tolerance: float = 0.5
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The candidate limbs the network weighs against each other, grouped as it weighs them.

    Per frame and side: the limbs from the girdle shoulder to every elbow candidate, and the limbs
    from each near-true elbow candidate to every wrist candidate. A candidate is true when it lies
    within ``tolerance`` × the true upper arm of the truth. Each group is its limbs' Eq. (5) input
    (motion pixels per squared unit; 0 beyond the maximum limb length, as at inference) and labels;
    groups with no true or no false limb carry no information and are left out.
    """
    groups = []
    for frame in frames:
        if frame.evidence is None:
            continue
        obs, unit = frame.evidence.observation, frame.evidence.person.unit
        width = params.limb_width * unit
        for side in SIDES:
            elbows, wrists = obs.candidates[f"elbow_{side}"], obs.candidates[f"wrist_{side}"]
            reach = tolerance * np.linalg.norm(frame.truth[f"shoulder_{side}"] - frame.truth[f"elbow_{side}"])
            elbow_ok = np.linalg.norm(elbows - frame.truth[f"elbow_{side}"], axis=1) <= reach
            wrist_ok = np.linalg.norm(wrists - frame.truth[f"wrist_{side}"], axis=1) <= reach
            upper = limb_pixel_counts(obs.energy, obs.shoulders[side][:1], elbows, width,
                                      params.max_upper_arm * unit)[0]
            candidates = [(upper, elbow_ok)]
            if elbow_ok.any():
                lower = limb_pixel_counts(obs.energy, elbows[elbow_ok], wrists, width,
                                          params.max_lower_arm * unit)
                candidates.extend((row, wrist_ok) for row in lower)
            groups.extend((counts / unit**2, ok) for counts, ok in candidates if 0 < ok.sum() < len(ok))
    return groups


def fit_logistic(
    groups: Sequence[tuple[np.ndarray, np.ndarray]],
    scales: Sequence[float] = tuple(np.geomspace(0.01, 2.0, 48)),
    offsets: Sequence[float] = (0.0, 0.05, 0.1, 0.2, 0.4, 0.8),
) -> tuple[float, float, float, float]:
    """Fit Eq. (5) with an offset, ``P(x|s) = 1 / (1 + exp(−(E − offset) / C))``, to the limbs the
    network compares: maximise, over a grid of ``C`` and offsets, the likelihood that each group's
    true limbs take the share ``Σ_true P / Σ_all P`` (a conditional logit).

    Only the evidence's ratios between a joint's candidates move the beliefs, so this is the fit
    that sets how many nats the evidence may move against the priors; a pooled true-vs-false
    regression would instead be confounded by how much the whole body moves in each frame.

    Returns
    -------
    (float, float, float, float)
        ``C``, the offset, and the mean log-likelihood per group at the fit and for evidence that
        says nothing (every candidate alike): their difference is what the evidence is worth.
    """
    if not groups:
        raise ValueError("calibration needs frames whose candidates include true and false limbs")
    # All groups in one array, true limbs first in each, so that one reduceat sums every group.
    features = np.concatenate([np.concatenate([f[ok], f[~ok]]) for f, ok in groups])
    sizes = np.array([len(ok) for _, ok in groups])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    true_ends = starts + np.array([ok.sum() for _, ok in groups])
    bounds = np.stack([starts, true_ends], 1).ravel()
    best = (-np.inf, 0.0, 0.0)
    for scale in scales:
        for offset in offsets:
            log_p = -np.logaddexp(0.0, -(features - offset) / scale)
            true_part = np.logaddexp.reduceat(log_p, bounds)[::2]
            everything = np.logaddexp.reduceat(log_p, starts)
            total = float(np.sum(true_part - everything))
            if total > best[0]:
                best = (total, float(scale), float(offset))
    flat = sum(np.log(labels.sum() / len(labels)) for _, labels in groups)
    return best[1], best[2], best[0] / len(groups), float(flat / len(groups))


def calibrate_evidence(
    frames: Sequence[TrainingFrame], base: EvidenceParams, widths: Sequence[float]
) -> tuple[EvidenceParams, list[dict[str, float]]]:
    """Eq. (5)'s ``C`` and offset fitted to the frames' candidate limbs (:func:`fit_logistic`) for
    each limb width, keeping the width whose fit picks the true limbs best. Returns the calibrated
    params and every width's fit."""
    fits = []
    for width in widths:
        params = replace(base, limb_width=float(width))
        scale, offset, fitted, flat = fit_logistic(limb_groups(frames, params))
        fits.append({"limb_width": float(width), "logistic_scale": scale, "logistic_offset": offset,
                     "log_likelihood": fitted, "log_likelihood_flat": flat})
    best = max(fits, key=lambda fit: fit["log_likelihood"])
    return replace(base, limb_width=best["limb_width"], logistic_scale=best["logistic_scale"],
                   logistic_offset=best["logistic_offset"]), fits


def with_evidence_params(frames: Sequence[TrainingFrame], params: EvidenceParams) -> list[TrainingFrame]:
    """The frames with their evidence recomputed under ``params`` (same candidates and energy)."""
    return [
        TrainingFrame(f.clip, f.truth, f.person,
                      None if f.evidence is None else frame_evidence(f.evidence.observation, params))
        for f in frames
    ]


def frame_errors(frames: Sequence[TrainingFrame], priors: ArmPriors, tolerance: float = 0.5) -> np.ndarray:
    """Per frame with evidence, whether single-frame labelling under ``priors`` puts any arm joint
    farther than ``tolerance`` × the true upper arm from the truth (the frame error of DESIGN §2)."""
    wrong = []
    for f in frames:
        if f.evidence is None:
            continue
        joints = infer_arms([f.evidence], {priors.view: priors}).joints
        wrong.append(any(
            np.linalg.norm(joints[name] - f.truth[name])
            > tolerance * np.linalg.norm(f.truth[f"shoulder_{name[-1]}"] - f.truth[f"elbow_{name[-1]}"])
            for name in ("elbow_l", "elbow_r", "wrist_l", "wrist_r")
        ))
    return np.array(wrong, dtype=bool)


def select_smoothing(
    frames: Sequence[TrainingFrame],
    view: str,
    settings: Sequence[tuple[float, float, float]],
    *,
    grid: PriorGrid | None = None,
) -> tuple[tuple[float, float, float], list[dict[str, object]]]:
    """Choose the histogram's (smoothing, floor, length_mix) by leave-one-clip-out: for each
    setting, train on all clips but one, label the held-out clip single-frame, and average the
    clips' frame error rates; the lowest wins. This asks how well the priors reach motions they were
    not trained on, using training clips only."""
    clips = sorted({f.clip for f in frames})
    if len(clips) < 2:
        raise ValueError("leave-one-clip-out needs at least two clips")
    table: list[dict[str, object]] = []
    rates: list[float] = []
    for smoothing, floor, length_mix in settings:
        per_clip = {}
        for clip in clips:
            priors = train_from_truth([f for f in frames if f.clip != clip], view, grid=grid,
                                      smoothing=smoothing, floor=floor, length_mix=length_mix)
            per_clip[clip] = float(np.mean(frame_errors([f for f in frames if f.clip == clip], priors)))
        rates.append(float(np.mean(list(per_clip.values()))))
        table.append({"smoothing": smoothing, "floor": floor, "length_mix": length_mix,
                      "loo_frame_error_rate": rates[-1], "per_clip": per_clip})
    best = int(np.argmin(rates))
    return tuple(settings[best]), table  # type: ignore[return-value]
