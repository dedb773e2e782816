"""Taylor's (2000) reconstruction of an articulated body from one image, under orthography.

A bone from joint 1 to joint 2 of length ``l`` projects as ``u1 − u2 = s(X1 − X2)``,
``v1 − v2 = s(Y1 − Y2)`` (Eqs. 15-16 of Gao & Shi), so its depth change is
``Z1 − Z2 = ±sqrt(l² − ((u1 − u2)² + (v1 − v2)²) / s²)`` (Eq. 17). Fixing the depth ``Z0`` of a root
joint and walking the skeleton recovers every joint up to one sign per bone. ``s`` is bounded below
by every bone (a bone cannot look longer than it is): ``s ≥ projected length / l``.

Sign rule (per bone, parent → child, in walking order):

1. *Joint limits*: for a hinge (elbow, knee) a sign that would fold the child bone back onto its
   parent beyond :data:`MAX_HINGE_FLEXION_DEG` is refused, when the other sign is allowed.
2. *Temporal consistency*: with a previous frame's pose, the sign whose depth change is closer to
   that frame's for the same bone.
3. Otherwise :data:`DEFAULT_SIGNS`: arms reach toward the camera (``Z`` decreases from shoulder to
   wrist) and the shins go back from the knees, the usual configuration of a person facing it.

References
----------
.. [1] C. J. Taylor, "Reconstruction of articulated objects from point correspondences in a single
   uncalibrated image", CVIU 80(3), 2000.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

BONE_FRACTIONS: dict[tuple[str, str], float] = {
    ("neck", "head"): 0.10,
    ("neck", "shoulder_l"): 0.129,
    ("neck", "shoulder_r"): 0.129,
    ("shoulder_l", "shoulder_r"): 0.259,
    ("shoulder_l", "elbow_l"): 0.186,
    ("shoulder_r", "elbow_r"): 0.186,
    ("elbow_l", "wrist_l"): 0.146,
    ("elbow_r", "wrist_r"): 0.146,
    ("neck", "pelvis"): 0.288,
    ("pelvis", "hip_l"): 0.0955,
    ("pelvis", "hip_r"): 0.0955,
    ("hip_l", "knee_l"): 0.245,
    ("hip_r", "knee_r"): 0.245,
    ("knee_l", "ankle_l"): 0.246,
    ("knee_r", "ankle_r"): 0.246,
}
"""Bone lengths as fractions of body height (segment proportions after Drillis & Contini, as
tabulated by Winter, *Biomechanics and Motor Control of Human Movement*). The shoulder-to-shoulder
bone lets a pose without a neck (paper 000's arms and girdle) be walked."""

DEFAULT_SIGNS: dict[tuple[str, str], float] = {
    ("shoulder_l", "elbow_l"): -1.0,
    ("shoulder_r", "elbow_r"): -1.0,
    ("elbow_l", "wrist_l"): -1.0,
    ("elbow_r", "wrist_r"): -1.0,
    ("knee_l", "ankle_l"): 1.0,
    ("knee_r", "ankle_r"): 1.0,
}
"""Sign of ``Z_child − Z_parent`` when nothing else decides (``+1`` for bones not listed)."""

HINGES: dict[str, str] = {"elbow_l": "shoulder_l", "elbow_r": "shoulder_r",
                          "knee_l": "hip_l", "knee_r": "hip_r"}
"""Hinge joint → the joint before it: the angle at the hinge is limited."""

MAX_HINGE_FLEXION_DEG = 160.0


def bone_lengths(height: float) -> dict[tuple[str, str], float]:
    """Bone lengths (metres) of a person ``height`` metres tall."""
    return {bone: fraction * height for bone, fraction in BONE_FRACTIONS.items()}


def minimum_scale(points: Mapping[str, np.ndarray], lengths: Mapping[tuple[str, str], float]) -> float:
    """The smallest orthographic scale ``s`` (pixels per metre) every bone allows:
    ``max over bones of projected length / l``."""
    ratios = [
        float(np.linalg.norm(np.asarray(points[a]) - np.asarray(points[b]))) / length
        for (a, b), length in lengths.items()
        if a in points and b in points
    ]
    if not ratios:
        raise ValueError("no bone has both joints in the pose")
    return max(ratios)


def depth_change(projected: np.ndarray, length: float, scale: float) -> float:
    """``|Z1 − Z2|`` of a bone from its projected offset ``(u1 − u2, v1 − v2)`` (Eq. 17)."""
    squared = length**2 - float(np.dot(projected, projected)) / scale**2
    return float(np.sqrt(max(squared, 0.0)))


@dataclass
class Reconstruction:
    """Joint positions (metres, camera axes: x right, y down, z away), the scale used, and the
    sign of ``Z_child − Z_parent`` chosen for each walked bone."""

    points: dict[str, np.ndarray]
    scale: float
    signs: dict[tuple[str, str], float]


def _flexion_deg(parent_bone: np.ndarray, child_bone: np.ndarray) -> float:
    """Angle between a bone and the next one's direction: 0 straight, 180 folded back."""
    denominator = np.linalg.norm(parent_bone) * np.linalg.norm(child_bone)
    if denominator == 0:
        return 0.0
    return float(np.degrees(np.arccos(np.clip(np.dot(parent_bone, child_bone) / denominator, -1, 1))))


def reconstruct(
    points: Mapping[str, np.ndarray],
    lengths: Mapping[tuple[str, str], float],
    *,
    scale: float | None = None,
    reference_depth: float = 3.0,
    root: str | None = None,
    previous: Mapping[str, np.ndarray] | None = None,
) -> Reconstruction:
    """Recover 3D joints from their orthographic projections (Taylor 2000; Eqs. 15-17 of Gao & Shi).

    Parameters
    ----------
    points : mapping of str to ndarray
        Pixel positions ``(u, v)`` of the joints present.
    lengths : mapping of (str, str) to float
        Bone lengths in metres (e.g. :func:`bone_lengths`), keyed ``(parent, child)``.
    scale : float, optional
        Pixels per metre; raised to :func:`minimum_scale` if below it. ``None`` uses the minimum,
        which makes the most foreshortened-looking bone parallel to the image.
    reference_depth : float
        ``Z0``: the root joint's depth (metres).
    root : str, optional
        The joint placed at ``(0, 0, Z0)`` offset by its image position; default ``neck`` if
        present, else the first joint of :data:`BONE_FRACTIONS` order in the pose.
    previous : mapping, optional
        The previous frame's reconstruction, for the temporal sign rule.

    Returns
    -------
    Reconstruction
        Joints reachable from the root through bones of the pose; ``X = (u − u_root)/s``,
        ``Y = (v − v_root)/s``.
    """
    present = {name: np.asarray(p, dtype=np.float64) for name, p in points.items()}
    bound = minimum_scale(present, lengths)
    s = bound if scale is None else max(scale, bound)
    if root is None:
        order = ["neck", *dict.fromkeys(j for bone in lengths for j in bone)]
        root = next((name for name in order if name in present), None)
    if root is None or root not in present:
        raise ValueError(f"root joint {root!r} is not in the pose")
    neighbours: dict[str, list[tuple[str, tuple[str, str]]]] = {name: [] for name in present}
    for bone in lengths:
        a, b = bone
        if a in present and b in present:
            neighbours[a].append((b, bone))
            neighbours[b].append((a, bone))
    origin = present[root]
    result = {root: np.array([0.0, 0.0, reference_depth])}
    parent_of: dict[str, str] = {}
    signs: dict[tuple[str, str], float] = {}
    queue = deque([root])
    while queue:
        joint = queue.popleft()
        for other, bone in neighbours[joint]:
            if other in result:
                continue
            offset = present[other] - present[joint]
            dz = depth_change(offset, lengths[bone], s)
            # Signs are defined parent → child along the bone as listed; walking it the other way
            # flips them.
            direction = 1.0 if bone == (joint, other) else -1.0
            choices = []
            for sign in (1.0, -1.0):
                z = result[joint][2] + sign * dz
                candidate = np.array([(present[other][0] - origin[0]) / s,
                                      (present[other][1] - origin[1]) / s, z])
                choices.append((sign, candidate))
            sign, position = _choose_sign(
                choices, joint, other, bone, direction, result, parent_of, previous
            )
            result[other] = position
            parent_of[other] = joint
            signs[bone] = sign * direction
            queue.append(other)
    return Reconstruction(points=result, scale=s, signs=signs)


def _choose_sign(
    choices: list[tuple[float, np.ndarray]],
    joint: str,
    other: str,
    bone: tuple[str, str],
    direction: float,
    result: Mapping[str, np.ndarray],
    parent_of: Mapping[str, str],
    previous: Mapping[str, np.ndarray] | None,
) -> tuple[float, np.ndarray]:
    """Apply the module's sign rule to the two candidate positions ``(sign, xyz)`` of ``other``,
    reached from ``joint``."""
    allowed = choices
    if joint in HINGES and parent_of.get(joint) == HINGES[joint]:
        before = result[joint] - result[HINGES[joint]]
        within = [
            c for c in choices
            if _flexion_deg(before, c[1] - result[joint]) <= MAX_HINGE_FLEXION_DEG
        ]
        if within:
            allowed = within
    if len(allowed) == 1:
        return allowed[0]
    if previous is not None and joint in previous and other in previous:
        was = float(previous[other][2] - previous[joint][2])
        return min(allowed, key=lambda c: abs((c[1][2] - result[joint][2]) - was))
    preferred = DEFAULT_SIGNS.get(bone, 1.0) * direction
    return next(c for c in allowed if c[0] == preferred)
