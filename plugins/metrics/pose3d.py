"""3D joint error: MPJPE after similarity (Procrustes) alignment, in units of the truth body height.

The alignment takes out what a monocular reconstruction cannot know (the position, orientation
and scale of the body), so what is left is the error of the pose itself (DESIGN §2).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np

from plugins.messages import JOINTS, Pose3D
from workbench.compare import Metric, Score, Series, Stream

MIN_ALIGNED_JOINTS = 3
HEIGHT_CHAIN = (("head", "neck"), ("neck", "pelvis"))
LEG_CHAINS = ((("hip_l", "knee_l"), ("knee_l", "ankle_l")), (("hip_r", "knee_r"), ("knee_r", "ankle_r")))


def similarity_align(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """The similarity transform ``s R x + t`` that best maps ``source`` onto ``target``.

    Least squares over rotations (no reflections), a uniform scale and a translation, solved in
    closed form by Umeyama (1991), "Least-squares estimation of transformation parameters between
    two point patterns", IEEE TPAMI 13(4), Eqs. (40)–(42).

    Parameters
    ----------
    source, target : (N, D) corresponding points, N ≥ 2.

    Returns
    -------
    ``(aligned, s, R, t)``: ``aligned = s * source @ R.T + t`` (N, D), the scale, the D×D rotation
    and the translation.

    Examples
    --------
    >>> src = np.array([[2.0, 0, 0], [-2, 0, 0], [0, 1, 0], [0, -1, 0]])
    >>> dst = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])
    >>> round(similarity_align(src, dst)[1], 6)
    0.6
    """
    mu_source, mu_target = source.mean(axis=0), target.mean(axis=0)
    x, y = source - mu_source, target - mu_target
    covariance = y.T @ x / len(source)
    u, singular, vt = np.linalg.svd(covariance)
    sign = np.ones(len(singular))
    # Umeyama's S: flip the least significant axis when the best orthogonal map is a reflection.
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[-1] = -1.0
    rotation = u @ np.diag(sign) @ vt
    variance = (x**2).sum() / len(source)
    scale = float((singular * sign).sum() / variance) if variance > 0 else 1.0
    translation = mu_target - scale * rotation @ mu_source
    return scale * source @ rotation.T + translation, scale, rotation, translation


def aligned_mpjpe(predicted: np.ndarray, truth: np.ndarray) -> float:
    """Mean per-joint position error of ``predicted`` (N, 3) after similarity alignment to ``truth``.

    >>> t = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])
    >>> round(aligned_mpjpe(t * [2, 1, 1], t), 6)
    0.3
    """
    aligned = similarity_align(predicted, truth)[0]
    return float(np.linalg.norm(aligned - truth, axis=1).mean())


def body_height(truth: np.ndarray, joints: Sequence[str]) -> float:
    """The length of the truth skeleton from head to ankles: head→neck→pelvis plus the mean leg
    (hip→knee→ankle). Unlike a bounding box it does not shrink when the person bends. Falls back to
    the largest extent of the joints when a chain joint is missing; NaN with fewer than 2 joints.

    >>> names = ["head", "neck", "pelvis", "hip_l", "knee_l", "ankle_l"]
    >>> pose = np.array([[0, 1.7, 0], [0, 1.5, 0], [0, 1.0, 0], [0.1, 1.0, 0], [0.1, 0.5, 0], [0.1, 0.1, 0]])
    >>> round(body_height(pose, names), 6)
    1.6
    """
    index = {name: i for i, name in enumerate(joints)}

    def length(chain: Sequence[tuple[str, str]]) -> float:
        if any(a not in index or b not in index for a, b in chain):
            return float("nan")
        return float(sum(np.linalg.norm(truth[index[a]] - truth[index[b]]) for a, b in chain))

    legs = [leg for leg in (length(chain) for chain in LEG_CHAINS) if np.isfinite(leg)]
    trunk = length(HEIGHT_CHAIN)
    if np.isfinite(trunk) and legs:
        return trunk + float(np.mean(legs))
    known = truth[~np.isnan(truth).any(axis=1)]
    if len(known) < 2:
        return float("nan")
    return float(np.ptp(known, axis=0).max())


def _people(message: object) -> dict[int, np.ndarray]:
    if not isinstance(message, Pose3D):
        return {}
    out = {}
    for person in message.people:
        array = np.full((len(JOINTS), 3), np.nan)
        for j, name in enumerate(JOINTS):
            joint = person.joints.get(name)
            if joint is not None:
                array[j] = (joint.x, joint.y, joint.z)
        out[person.id] = array
    return out


def pair_people(run: dict[int, np.ndarray], truth: dict[int, np.ndarray]) -> dict[int, np.ndarray | None]:
    """Each truth person's predicted pose: the same id, or the only person when each side has one
    (a reconstruction's frame need not be the truth's, so positions cannot pair people)."""
    if len(run) == 1 and len(truth) == 1:
        return {next(iter(truth)): next(iter(run.values()))}
    return {tid: run.get(tid) for tid in truth}


class Pose3DError(Metric):
    """MPJPE of a run's 3D poses after Procrustes alignment, in truth body heights."""

    name: ClassVar[str] = "pose3d"
    title: ClassVar[str] = "3D joints"
    run_type: ClassVar[str] = Pose3D.type_name
    truth_topic: ClassVar[str | None] = "/truth/pose3d"

    def evaluate(self, run: Mapping[str, Stream], truth: Stream | None, frames: np.ndarray) -> list[Score]:
        assert truth is not None
        return [self._score(topic, stream, truth, frames) for topic, stream in run.items()]

    def _score(self, topic: str, run: Stream, truth: Stream, frames: np.ndarray) -> Score:
        truth_people = [_people(truth.at(f)) for f in frames.tolist()]
        heights: dict[int, list[float]] = {}
        for people in truth_people:
            for pid, pose in people.items():
                heights.setdefault(pid, []).append(body_height(pose, JOINTS))
        # One height per person for the whole clip: a per-frame one would move with the pose.
        height = {pid: float(np.nanmedian(h)) if np.isfinite(h).any() else np.nan for pid, h in heights.items()}
        errors = np.full(len(frames), np.nan)
        scales: list[float] = []
        predicted_joints = truth_joints = 0
        for i, (frame, people) in enumerate(zip(frames.tolist(), truth_people, strict=True)):
            frame_errors = []
            for pid, predicted in pair_people(_people(run.at(frame)), people).items():
                known_truth = ~np.isnan(people[pid]).any(axis=1)
                truth_joints += int(known_truth.sum())
                if predicted is None:
                    continue
                both = known_truth & ~np.isnan(predicted).any(axis=1)
                predicted_joints += int(both.sum())
                if both.sum() < MIN_ALIGNED_JOINTS or not np.isfinite(height[pid]):
                    continue
                aligned, scale, _, _ = similarity_align(predicted[both], people[pid][both])
                frame_errors.append(float(np.linalg.norm(aligned - people[pid][both], axis=1).mean()) / height[pid])
                scales.append(scale)
            if frame_errors:
                errors[i] = float(np.mean(frame_errors))
        known = errors[~np.isnan(errors)]
        summary = {
            "mpjpe": float(known.mean()) if known.size else float("nan"),
            "mpjpe.median": float(np.median(known)) if known.size else float("nan"),
            "coverage": predicted_joints / truth_joints if truth_joints else float("nan"),
            "frames_scored": float(known.size),
        }
        return Score(
            metric=self.name,
            topic=topic,
            summary=summary,
            per_frame={"mpjpe": Series(frames, errors, "aligned MPJPE (truth body heights)")},
            details={
                "units": "truth body height (head→neck→pelvis + mean hip→knee→ankle)",
                "body_height": height,
                "alignment_scale_median": float(np.median(scales)) if scales else None,
                "truth_topic": self.truth_topic,
            },
            percent=frozenset({"coverage"}),
            lower_is_better=frozenset({"mpjpe", "mpjpe.median"}),
        )
