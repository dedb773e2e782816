"""The shoulder girdle from the face and a pose assumption (Gao & Shi, paper 000, §4.1.2).

"We first generate approximate positions of shoulder joints based on assumption of human pose": an
upright upper body whose shoulders hang below the face, spread in proportion to its size. The
proportions depend on what the box encloses: a Haar face box covers brows to mouth, a skin-head
box the whole head. They were measured on MoveNet keypoints of the real clip ``pose_1`` (face boxes)
and on the renderer's truth (head boxes), in units of the box. The head box's drop is the median
over the front training renders' upright frames facing the camera (12 clips, upper-body framing;
true shoulders well below the box and apart): 0.654, where 0.8 (measured on a walk) put the
girdle an eighth of an upper arm too low on most other motions. Its half width stays 0.75: the
same frames' median is 0.93, but the narrower girdle misses fewer of all training frames' true
shoulders by more than half an upper arm (``benchmarks/girdle_proportions.py``;
``notes/paper000_inference.md``, session 6).

The assumption is only a prior: a dancer leans, bends toward the camera and turns, and then the
upright girdle misses the shoulders by an upper arm or more. :func:`girdle_hypotheses` samples the
assumption's uncertainty — the girdle leaned about the head, its drop shortened (a torso bent
toward the camera) and its width narrowed or reversed (a body turned away) — so the elbow search
about the shoulders (§4.1.2) still starts from a shoulder near the true one; the upright girdle
stays the first, best-scored hypothesis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plugins.messages.features import Face

GIRDLE_PROPORTIONS = {
    # box kind: (shoulder drop below the box centre / box height,
    #            half shoulder width / box width, upper-arm length / box height)
    "face": (1.2, 1.15, 1.25),
    "head": (0.654, 0.75, 1.2),
}

VIEW_SPREAD = {"front": 1.0, "left": float(np.cos(np.radians(45))), "right": float(np.cos(np.radians(45)))}
"""Foreshortening of the shoulder width in the paper's three views (body turned ±45°)."""

ARM_WIDTH_OF_UPPER_ARM = 0.45
"""Upper-arm width as a share of its length (anthropometric, about 12 cm / 28 cm)."""


@dataclass(frozen=True)
class Girdle:
    """Assumed shoulders (pixels; ``left`` is the person's own left) and the arm's scale."""

    left: np.ndarray
    right: np.ndarray
    upper_arm: float
    arm_width: float

    def shoulder(self, side: str) -> np.ndarray:
        return self.left if side == "l" else self.right


def shoulder_girdle(
    box: tuple[float, float, float, float], view: str = "front", kind: str = "face"
) -> Girdle:
    """Shoulders under a face or head box ``(x, y, w, h)`` for a view ``front``, ``left`` or ``right``.

    In a frontal view the person's own left shoulder is on the image right. A turned view
    foreshortens the girdle by cos 45°; the head stays over its centre.

    Examples
    --------
    >>> g = shoulder_girdle((100, 50, 20, 20), "front", "face")
    >>> g.left.tolist(), g.right.tolist()
    ([133.0, 84.0], [87.0, 84.0])
    """
    drop, half_width, upper = GIRDLE_PROPORTIONS[kind]
    x, y, w, h = box
    cx, cy = x + w / 2, y + h / 2
    spread = half_width * w * VIEW_SPREAD.get(view, 1.0)
    shoulder_y = cy + drop * h
    upper_arm = upper * h
    return Girdle(
        left=np.array([cx + spread, shoulder_y]),
        right=np.array([cx - spread, shoulder_y]),
        upper_arm=upper_arm,
        arm_width=ARM_WIDTH_OF_UPPER_ARM * upper_arm,
    )


def face_girdle(face: Face, view: str | None = None) -> Girdle:
    """The girdle under a tracked :class:`Face`; ``view`` overrides the face's own view."""
    return shoulder_girdle((face.x, face.y, face.w, face.h), view or face.view, face.encloses)


LEANS_DEG = (0.0, -45.0, 45.0)
"""Torso lean about the head centre (image plane), degrees."""

SPREADS = (1.0, 0.3, -0.4)
"""Shoulder width as a share of the assumed: square on, turned side-on, turned away (reversed)."""

DROPS = (1.0, 0.4)
"""Shoulder drop below the head as a share of the assumed: upright, bent toward the camera."""


LEAN_ROTATIONS = np.array(
    [[[c, -s], [s, c]] for c, s in ((np.cos(np.radians(lean)), np.sin(np.radians(lean))) for lean in LEANS_DEG)]
)
"""The rotation matrix of each of :data:`LEANS_DEG`."""


def girdle_hypotheses(girdle: Girdle, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The girdle under every lean × spread × drop of :data:`LEANS_DEG`, :data:`SPREADS`,
    :data:`DROPS`, about the head ``centre``; the upright girdle first.

    Each hypothesis moves both shoulders' offsets from the head centre ``v`` to
    ``R(lean) · diag(spread, drop) · v``. The prior score of a hypothesis falls with how far it
    departs from the upright assumption: ``cos(lean) · |spread| · drop``, so 1 for the upright one.

    Returns
    -------
    shoulders : ndarray
        H × 2 × 2: each hypothesis' (left, right) shoulder (x, y), lean by lean, then spread by
        spread, then drop by drop.
    scores : ndarray
        H, the prior score of each, in (0, 1].
    """
    centre = np.asarray(centre, np.float64)
    scales = np.array([[[spread, drop]] for spread in SPREADS for drop in DROPS])
    offsets = (np.stack([girdle.left, girdle.right]) - centre)[None] * scales
    # A stack of matrix × column products is one matrix × vector product each, the same
    # arithmetic as rotating each offset alone.
    rotated = np.matmul(LEAN_ROTATIONS[:, None, None], offsets[None, ..., None])[..., 0]
    shoulders = (centre + rotated).reshape(-1, 2, 2)
    scores = LEAN_ROTATIONS[:, 0, 0, None, None] * np.abs(SPREADS)[:, None] * np.asarray(DROPS)
    return shoulders, scores.reshape(-1)
