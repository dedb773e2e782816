"""Node types of the Markov-network inference: thin adapters from messages to :mod:`model`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.inference.limb_evidence import MotionPixelSums
from plugins.inference.model import (
    ELBOW_REFINE_RADIUS,
    STATE_JOINTS,
    ArmEstimate,
    EvidenceParams,
    FrameEvidence,
    FrameObservation,
    frame_evidence,
    infer_arms,
)
from plugins.inference.priors import VIEWS, ArmPriors, default_prior_paths
from plugins.messages import Candidates, Joint2D, JointCandidates, Mask, Person2D, Pose2D, ViewLabel
from plugins.messages.candidates import HAND_SCORE
from plugins.messages.inference import BeliefHistory, Beliefs, JointBelief
from workbench import Context, Input, InputError, Kind, Node, Output, Window

GIRDLE_JOINTS = ("shoulder_l", "shoulder_r")


class ArmInferenceParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    priors: dict[str, str] = Field(
        default_factory=dict,
        description="view → prior table file (.npz); views not named use the shipped tables",
    )
    views: list[Literal["front", "left", "right"]] = Field(default_factory=lambda: list(VIEWS))
    limb_width: float = Field(
        EvidenceParams.limb_width, gt=0, description="cardboard limb width, shoulder widths"
    )
    max_upper_arm: float = Field(
        EvidenceParams.max_upper_arm, gt=0, description="longest upper arm, shoulder widths"
    )
    max_lower_arm: float = Field(
        EvidenceParams.max_lower_arm, gt=0, description="longest lower arm, shoulder widths"
    )
    logistic_scale: float = Field(
        EvidenceParams.logistic_scale, gt=0, description="Eq. 5's C, motion pixels / unit²"
    )
    logistic_offset: float = Field(
        EvidenceParams.logistic_offset, description="Eq. 5's offset, motion pixels / unit²"
    )
    wrist_skin: float = Field(
        EvidenceParams.wrist_skin, ge=0,
        description="log-odds of a skin-blob wrist candidate over a motion-found one",
    )
    wrist_separation: float = Field(
        EvidenceParams.wrist_separation, ge=0,
        description="log penalty of two wrists within a hand's span of each other",
    )
    foreground_weight: float = Field(
        EvidenceParams.foreground_weight, ge=0,
        description="weight of the foreground's limb evidence, when that input is given",
    )
    foreground_scale: float = Field(
        EvidenceParams.foreground_scale, gt=0,
        description="logistic scale of the foreground's band contrast, pixels / unit²",
    )
    upper_arm_evidence: Literal["count", "fill"] = Field(
        EvidenceParams.upper_arm_evidence,
        description="upper arm's evidence: Eq. 5's motion-pixel count, or the share of its rectangle that moved",
    )
    fill_scale: float = Field(
        EvidenceParams.fill_scale, gt=0, description="logistic scale of the upper arm's fill (a share)"
    )
    fill_offset: float = Field(
        EvidenceParams.fill_offset, description="fill at which an upper arm is as likely as not"
    )
    inference: Literal["marginal", "map"] = "marginal"
    elbow_refine_radius: float = Field(
        ELBOW_REFINE_RADIUS, ge=0,
        description="after inference, move each elbow to its most likely point this near (shoulder widths; 0: off)",
    )

    def evidence(self) -> EvidenceParams:
        """The model's evidence settings: the params of the same names."""
        return EvidenceParams(**{f.name: getattr(self, f.name) for f in fields(EvidenceParams)})


class MultiFrameParams(ArmInferenceParams):
    window: int = Field(7, ge=1, description="frames in the window (paper: 7)")
    align: Literal["centre", "trailing"] = Field(
        "centre", description="report the window's centre frame, or its latest (low latency)"
    )
    temporal_sigma: float = Field(0.25, gt=0, description="Eq. 12's σ, shoulder widths")
    schedule: Literal["sequential", "flooding"] = Field(
        "sequential", description="loopy BP message order: in-place sweeps, or all at once"
    )
    history_joints: list[Literal["elbow_l", "elbow_r", "wrist_l", "wrist_r"]] = Field(
        default_factory=lambda: ["elbow_l", "wrist_l"],
        description="joints whose belief history is output (paper Fig. 7(c) shows two)",
    )
    max_iterations: int = Field(30, ge=1)
    tolerance: float = Field(1e-4, gt=0, description="largest message change at convergence")
    damping: float = Field(0.0, ge=0, lt=1)


def load_view_priors(params: ArmInferenceParams) -> dict[str, ArmPriors]:
    """The prior tables of the params' views, from the named files or the shipped defaults."""
    unknown = set(params.priors) - set(VIEWS)
    if unknown:
        raise InputError(f"priors named for unknown views {sorted(unknown)}; views are {VIEWS}")
    defaults = default_prior_paths()
    loaded = {}
    for view in params.views:
        path = Path(params.priors.get(view, defaults[view]))
        if not path.is_file():
            raise InputError(
                f"prior table {path} for view '{view}' not found "
                "(train one with `workbench train priors`)"
            )
        try:
            loaded[view] = ArmPriors.load(path)
        except (ValueError, OSError, KeyError) as error:
            raise InputError(f"cannot read prior table {path}: {error}") from error
    return loaded


IMAGE_MARGIN = 1.0
"""Pixels beyond the image border within which a candidate is still kept (rounding of a border
point); anything further out cannot be a visible joint."""


def usable_candidates(
    joints: Sequence[JointCandidates], shape: tuple[int, int], margin: float = IMAGE_MARGIN
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per joint, its candidate points (``K × 2``, float64) and scores without the unusable ones.

    A candidate is dropped when its position or score is not finite (NaN, inf) or it lies more
    than ``margin`` pixels outside the ``height × width`` image (``shape``), i.e. outside
    ``[-margin, width + margin] × [-margin, height + margin]``: downstream, the prior grid's
    index of a NaN is garbage and a far-off point only wastes a state. All joints are tested in
    one pass: a frame's joints have a few candidates each, and the tests' fixed cost is most of it.
    """
    points = [np.asarray(joint.points, dtype=np.float64).reshape(-1, 2) for joint in joints]
    scores = [np.asarray(joint.scores, dtype=np.float64).reshape(-1) for joint in joints]
    counts = [len(p) for p in points]
    if counts != [len(s) for s in scores]:
        raise ValueError(f"candidates with {counts} points but {[len(s) for s in scores]} scores")
    all_points, all_scores = np.concatenate(points), np.concatenate(scores)
    height, width = shape
    keep = np.all(np.isfinite(all_points), axis=1) & np.isfinite(all_scores)
    keep &= (all_points[:, 0] >= -margin) & (all_points[:, 0] <= width + margin)
    keep &= (all_points[:, 1] >= -margin) & (all_points[:, 1] <= height + margin)
    bounds = np.cumsum([0, *counts]).tolist()
    return [(p[keep[lo:hi]], s[keep[lo:hi]])
            for p, s, lo, hi in zip(points, scores, bounds, bounds[1:], strict=False)]


MIN_GIRDLE_SCORE = 1e-3
"""Girdle hypotheses' prior scores are floored here before their log is taken: a generator that
scores a girdle 0 still leaves it a (poor) chance."""


def observation_from_messages(
    candidates: Candidates, energy: Mask, foreground: Mask | None = None
) -> FrameObservation | None:
    """The model's view of one frame, or ``None`` when a joint the model needs has no candidate.

    Unusable candidates (:func:`usable_candidates`) are dropped first, for every joint including
    the girdle, so a joint left with none takes the missing-joint path.
    """
    names = (*STATE_JOINTS, *GIRDLE_JOINTS)
    if any(name not in candidates.joints for name in names):
        return None
    usable = dict(zip(names, usable_candidates([candidates.joints[name] for name in names],
                                                energy.mask.shape[:2]), strict=True))
    if any(len(points) == 0 for points, _ in usable.values()):
        return None
    shoulders, shoulder_scores = {}, {}
    for name in GIRDLE_JOINTS:
        points, scores = usable[name]
        # The best-scored girdle candidate fixes the person frame; the others compete afterwards.
        order = np.argsort(-scores, kind="stable")
        shoulders[name[-1]] = points[order]
        shoulder_scores[name[-1]] = np.clip(scores[order], MIN_GIRDLE_SCORE, None)
    if np.linalg.norm(shoulders["l"][0] - shoulders["r"][0]) < 1.0:
        return None
    return FrameObservation(
        frame=candidates.frame,
        candidates={name: usable[name][0] for name in STATE_JOINTS},
        shoulders=shoulders,
        energy=MotionPixelSums.from_mask(energy.mask),
        shoulder_scores=shoulder_scores,
        hands={name: usable[name][1] > HAND_SCORE for name in STATE_JOINTS if name.startswith("wrist")},
        foreground=None if foreground is None else MotionPixelSums.from_mask(foreground.mask),
    )


def estimate_messages(
    estimate: ArmEstimate | None, evidence: FrameEvidence | None
) -> tuple[Pose2D, ViewLabel, Beliefs, BeliefHistory]:
    """The output messages of one frame (empty ones when nothing was inferred)."""
    if estimate is None or evidence is None:
        return Pose2D(), ViewLabel(view="other"), Beliefs(), BeliefHistory()
    joints = {}
    for name, position in estimate.joints.items():
        confidence = float(estimate.beliefs[name][estimate.chosen[name]]) if name in estimate.chosen else 1.0
        joints[name] = Joint2D(x=float(position[0]), y=float(position[1]), confidence=confidence)
    candidates = evidence.observation.candidates
    beliefs = Beliefs(
        view=estimate.view,
        view_scores=estimate.view_scores,
        joints={
            name: JointBelief(
                points=candidates[name], belief=estimate.beliefs[name], chosen=estimate.chosen[name]
            )
            for name in STATE_JOINTS
        },
        iterations=estimate.iterations,
        converged=estimate.converged,
    )
    history = BeliefHistory(view=estimate.view, joints=estimate.history)
    return (
        Pose2D(people=[Person2D(id=0, joints=joints)]),
        ViewLabel(view=estimate.view),
        beliefs,
        history,
    )


class SingleFrameInference(Node):
    name = "inference.single_frame"
    kind = Kind.PER_FRAME
    inputs = {
        "candidates": Input(Candidates, doc="joint candidates, with the shoulder-girdle estimate"),
        "energy": Input(Mask, doc="the motion-energy image E_τ"),
        "foreground": Input(
            Mask, required=False, doc="a still camera's foreground: evidence of limbs that do not move"
        ),
    }
    outputs = {
        "pose2d": Output(Pose2D, doc="arm joints and the shoulders used"),
        "view": Output(ViewLabel, doc="the view whose priors explain the frame best"),
        "beliefs": Output(Beliefs, doc="per arm joint, the belief over its candidates"),
    }
    Params = ArmInferenceParams
    doc = (
        "Gao & Shi's single-frame Markov network: limb evidence from motion energy, learned priors "
        "per view, exact belief propagation on the arm chains, best view wins."
    )

    def __init__(self, params: ArmInferenceParams, context: Context) -> None:
        super().__init__(params, context)
        self.priors = load_view_priors(params)
        self.evidence_params = params.evidence()

    def process(
        self, frame: int, candidates: Candidates, energy: Mask, foreground: Mask | None = None
    ) -> dict:
        observation = observation_from_messages(candidates, energy, foreground)
        evidence = estimate = None
        if observation is not None:
            evidence = frame_evidence(observation, self.evidence_params)
            estimate = infer_arms([evidence], self.priors, inference=self.params.inference,
                                  elbow_refine_radius=self.params.elbow_refine_radius)
        pose, view, beliefs, _ = estimate_messages(estimate, evidence)
        return {"pose2d": pose, "view": view, "beliefs": beliefs}


class MultiFrameInference(Node):
    name = "inference.multi_frame"
    kind = Kind.WINDOWED
    inputs = SingleFrameInference.inputs
    outputs = {
        **SingleFrameInference.outputs,
        "history": Output(BeliefHistory, doc="beliefs of the frame's nodes after each BP iteration"),
    }
    Params = MultiFrameParams
    doc = (
        "Gao & Shi's multi-frame Markov network: a window of frames whose joints are linked in time "
        "(Eq. 12), loopy belief propagation, best view wins; reports the window's centre or latest."
    )

    def __init__(self, params: MultiFrameParams, context: Context) -> None:
        super().__init__(params, context)
        self.priors = load_view_priors(params)
        self.evidence_params = params.evidence()
        # Each frame's evidence serves every window it falls in; keyed by frame, so the cache is
        # the same whatever order windows come in.
        self._evidence: dict[int, FrameEvidence | None] = {}

    def window(self) -> Window:
        return Window(self.params.window, align=self.params.align)

    def _frame_evidence(
        self, candidates: Candidates, energy: Mask, foreground: Mask | None
    ) -> FrameEvidence | None:
        if candidates.frame not in self._evidence:
            observation = observation_from_messages(candidates, energy, foreground)
            self._evidence[candidates.frame] = (
                None if observation is None else frame_evidence(observation, self.evidence_params)
            )
        return self._evidence[candidates.frame]

    def process(
        self,
        frame: int,
        candidates: list[Candidates],
        energy: list[Mask],
        foreground: list[Mask] | None = None,
    ) -> dict:
        masks: list[Mask | None] = list(foreground) if foreground is not None else [None] * len(energy)
        by_frame = {
            c.frame: self._frame_evidence(c, e, m)
            for c, e, m in zip(candidates, energy, masks, strict=True)
        }
        for old in [f for f in self._evidence if abs(f - frame) >= self.params.window]:
            del self._evidence[old]
        # The window's usable frames: the run of consecutive frames with evidence around `frame`.
        run = []
        if by_frame.get(frame) is not None:
            start = frame
            while by_frame.get(start - 1) is not None:
                start -= 1
            while by_frame.get(start) is not None:
                run.append(start)
                start += 1
        estimate = None
        if run:
            estimate = infer_arms(
                [by_frame[f] for f in run], self.priors,
                output_index=run.index(frame),
                temporal_sigma=self.params.temporal_sigma,
                inference=self.params.inference,
                schedule=self.params.schedule,
                max_iterations=self.params.max_iterations,
                tolerance=self.params.tolerance,
                damping=self.params.damping,
                elbow_refine_radius=self.params.elbow_refine_radius,
            )
        pose, view, beliefs, history = estimate_messages(estimate, by_frame.get(frame))
        history.joints = {
            name: values for name, values in history.joints.items()
            if name in self.params.history_joints
        }
        return {"pose2d": pose, "view": view, "beliefs": beliefs, "history": history}
