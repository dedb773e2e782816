"""The pose descriptor: relative angles between bodies, independent of position, size and heading.

Paper 001, Sec. 2: "the relative angles between the ragdoll's body parts are calculated to obtain a
pose representation independent from global position and size and length of body parts", and the
motion-capture database is recalculated into the same representation. Here it is computed from the
15 joint positions, so one function serves the ragdoll and every capture frame: each bone's unit
direction in the body's heading frame (up, and the person's left projected off the vertical). Bone
lengths, the position and the heading (rotation about the vertical) drop out; the lean of the
trunk — how a runner differs from a walker — stays.

Skeletons disagree on where their ``pelvis`` joint sits: a capture's root is between the hips, the
ragdoll's lumbosacral joint a few centimetres above them. The descriptor therefore uses only
vectors every skeleton agrees on — the trunk from the hips' midpoint to the neck, the hip line,
the limbs — so that a ragdoll in a capture's exact pose matches it at distance ~0 rather than with a
fixed 30–50° error on two pelvis bones (which hid the legs' swing behind a constant offset).
"""

from __future__ import annotations

import math

import numpy as np

from plugins.messages import JOINTS
from plugins.ragdoll.body import JOINT_INDEX, stature

DESCRIPTOR_VERSION = 3
"""Bumped whenever the descriptor changes, so cached databases are rebuilt."""

SKELETON: tuple[tuple[str, str], ...] = (
    ("pelvis", "neck"), ("neck", "head"),
    ("neck", "shoulder_l"), ("neck", "shoulder_r"),
    ("shoulder_l", "elbow_l"), ("shoulder_r", "elbow_r"),
    ("elbow_l", "wrist_l"), ("elbow_r", "wrist_r"),
    ("pelvis", "hip_l"), ("pelvis", "hip_r"),
    ("hip_l", "knee_l"), ("hip_r", "knee_r"),
    ("knee_l", "ankle_l"), ("knee_r", "ankle_r"),
)
"""The 14 bones of the skeleton, as drawn."""

BONES: tuple[tuple[str, str], ...] = (
    ("pelvis", "neck"), ("neck", "head"),
    ("neck", "shoulder_l"), ("neck", "shoulder_r"),
    ("shoulder_l", "elbow_l"), ("shoulder_r", "elbow_r"),
    ("elbow_l", "wrist_l"), ("elbow_r", "wrist_r"),
    ("hip_r", "hip_l"),
    ("hip_l", "knee_l"), ("hip_r", "knee_r"),
    ("knee_l", "ankle_l"), ("knee_r", "ankle_r"),
)
"""The 13 vectors whose directions make the descriptor (3 numbers each: 39 in all); ``pelvis``
here is the hips' midpoint (:func:`canonical_pose`)."""

_PROXIMAL = np.array([JOINT_INDEX[a] for a, _ in BONES])
_DISTAL = np.array([JOINT_INDEX[b] for _, b in BONES])
_PELVIS = JOINT_INDEX["pelvis"]
_HIP_L, _HIP_R = JOINT_INDEX["hip_l"], JOINT_INDEX["hip_r"]
_SHOULDER_L, _SHOULDER_R = JOINT_INDEX["shoulder_l"], JOINT_INDEX["shoulder_r"]
# (a × b)_k = a_{k+1} b_{k+2} − a_{k+2} b_{k+1}: the cross product as two gathers per side.
_NEXT, _AFTER = np.array([1, 2, 0]), np.array([2, 0, 1])
_MIRROR = np.array([
    JOINT_INDEX[n[:-2] + ("_r" if n.endswith("_l") else "_l")] if n[-2:] in ("_l", "_r") else i
    for i, n in enumerate(JOINTS)
])
Y_UP = np.array([0.0, 1.0, 0.0])


def heading_frame(joints: np.ndarray, up: np.ndarray = Y_UP) -> np.ndarray:
    """Rotation (…, 3, 3) whose columns are the person's left, up and forward axes.

    Left is the mean of the hip and shoulder lines (right → left) with its vertical part removed;
    forward = left × up. The frame therefore turns with the person's heading only.

    Parameters
    ----------
    joints : (..., 15, 3) array in JOINTS order.
    up : (3,) array, the world's up direction in the joints' frame (y for captures; in the camera
        frame, the camera rotation applied to y).
    """
    # Written for one pose as much as for a clip: per frame, numpy's per-call cost is the cost,
    # so reductions are array methods and the cross product two gathers (np.cross costs more).
    j = np.asarray(joints, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64)
    u = u / np.sqrt(u.dot(u))
    lateral = (j[..., _HIP_L, :] - j[..., _HIP_R, :]) + (j[..., _SHOULDER_L, :] - j[..., _SHOULDER_R, :])
    lateral = lateral - (lateral * u).sum(axis=-1, keepdims=True) * u
    length = np.sqrt((lateral * lateral).sum(axis=-1, keepdims=True))
    lateral = lateral / np.maximum(length, 1e-9)
    frame = np.empty(lateral.shape + (3,))
    frame[..., 0] = lateral
    frame[..., 1] = u
    frame[..., 2] = lateral[..., _NEXT] * u[_AFTER] - lateral[..., _AFTER] * u[_NEXT]
    return frame


def hip_centre(joints: np.ndarray) -> np.ndarray:
    """The midpoint (…, 3) of the hips: the one pelvis point every skeleton agrees on."""
    j = np.asarray(joints, dtype=np.float64)
    return 0.5 * (j[..., _HIP_L, :] + j[..., _HIP_R, :])


def hip_pelvis(joints: np.ndarray) -> np.ndarray:
    """A copy of joints (…, 15, 3) with ``pelvis`` moved to the hips' midpoint (see module note)."""
    j = np.array(joints, dtype=np.float64)
    j[..., _PELVIS, :] = hip_centre(j)
    return j


def canonical_pose(joints: np.ndarray, up: np.ndarray = Y_UP, frame: np.ndarray | None = None) -> np.ndarray:
    """Joints (…, 15, 3) in the heading frame, in units of :func:`stature`, with :func:`hip_pelvis`
    at the origin. ``frame``: the joints' :func:`heading_frame`, when the caller has it already."""
    j = hip_pelvis(joints)
    frame = heading_frame(j, up) if frame is None else frame
    centred = j - j[..., _PELVIS, None, :]
    local = np.einsum("...ji,...nj->...ni", frame, centred)
    return local / np.maximum(stature(j), 1e-9)[..., None, None]


def mirror_canonical(canonical: np.ndarray) -> np.ndarray:
    """The left-right mirror image of canonical poses (…, 15, 3): x negated, sides swapped."""
    mirrored = np.array(canonical, dtype=np.float64)[..., _MIRROR, :]
    mirrored[..., 0] *= -1.0
    return mirrored


def pose_descriptor(joints: np.ndarray, up: np.ndarray = Y_UP, frame: np.ndarray | None = None) -> np.ndarray:
    """The pose descriptor (…, 39) of paper 001: bone directions relative to the heading frame.

    Invariant to translation, uniform scale, bone lengths and rotation about ``up``. The Euclidean
    distance between two descriptors is, per bone, the chord of the angle between the bones'
    directions, so nearest neighbours are nearest in relative angles.

    Parameters
    ----------
    joints : (..., 15, 3) array in JOINTS order (any units, any frame).
    up : (3,) array, the up direction in that frame.
    frame : (..., 3, 3) array, optional; the joints' :func:`heading_frame` if already computed.

    Returns
    -------
    (..., 39) array: 13 unit vectors (:data:`BONES`), flattened.

    Examples
    --------
    >>> from plugins.ragdoll.body import rest_joints
    >>> d = pose_descriptor(rest_joints())
    >>> bool(np.allclose(d[:3], [0.0, 1.0, 0.0]))  # the spine points up
    True
    """
    local = canonical_pose(joints, up, frame)
    bones = local.take(_DISTAL, axis=-2) - local.take(_PROXIMAL, axis=-2)
    bones = bones / np.maximum(np.sqrt((bones * bones).sum(axis=-1, keepdims=True)), 1e-9)
    return bones.reshape(*bones.shape[:-2], 3 * len(BONES))


def temporal_descriptor(
    descriptors: np.ndarray, history: int, mode: str = "stack", weight: float = 1.0
) -> np.ndarray:
    """Descriptors (T, D) of consecutive frames to ones that also see the previous frames.

    The paper's named next step, "predictions that use the previous frames". ``mode="stack"``
    appends the descriptors of frames t−1 … t−history+1; ``mode="velocity"`` appends the differences
    d_t − d_{t−k} for k = 1 … history−1. ``weight`` scales the appended part (0 ignores it). Frames
    before the first repeat it. ``history=1`` returns the input.

    Returns
    -------
    (T, D · history) array.
    """
    d = np.asarray(descriptors, dtype=np.float64)
    if history <= 1:
        return d
    if mode not in ("stack", "velocity"):
        raise ValueError(f"temporal mode must be 'stack' or 'velocity', not '{mode}'")
    t = np.arange(len(d))
    parts = [d]
    for k in range(1, history):
        past = d[np.maximum(t - k, 0)]
        parts.append(weight * (past if mode == "stack" else d - past))
    return np.concatenate(parts, axis=-1)


def travel_speed(hips: np.ndarray, statures: np.ndarray, fps: float, window: int, up: np.ndarray = Y_UP) -> np.ndarray:
    """Horizontal speed (T,) of the hips over the trailing ``window`` frames, in statures per second.

    What a pose cannot show: a runner covers about four times a walker's ground per second (the
    library's captures: 2.4 vs 0.67 statures/s), while from the front a walking and a running
    pose differ mostly along the depth the rays barely see. Speed in statures is independent of
    the person's size and of the depth the camera assumes. The first frame, with no past, takes
    the next frame's displacement when there is one (a capture's start) and 0 otherwise.

    Parameters
    ----------
    hips : (T, 3) array
        Consecutive hip midpoints (:func:`hip_centre`).
    statures : (T,) array
        The person's stature per frame, same units.
    fps : float
        Frames per second of ``hips``.
    window : int
        Trailing frames the displacement spans (fewer at the start).
    up : (3,) array
        The vertical, whose part of the displacement (the bob) is left out.

    Examples
    --------
    >>> hips = np.outer(np.arange(5.0), [0.1, 0.0, 0.0])  # 0.1 m per frame at 10 fps
    >>> travel_speed(hips, np.full(5, 2.0), 10.0, 2).round(2).tolist()
    [0.5, 0.5, 0.5, 0.5, 0.5]
    """
    h = np.asarray(hips, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    t = np.arange(len(h))
    start = np.maximum(t - max(int(window), 1), 0)
    stop = t.copy()
    first = stop == start
    stop[first] = np.minimum(t[first] + 1, len(h) - 1)
    shift = h[stop] - h[start]
    shift = shift - np.outer(shift @ u, u)
    frames = np.maximum(stop - start, 1)
    speed = np.linalg.norm(shift, axis=1) * fps / frames
    return speed / np.maximum(np.asarray(statures, dtype=np.float64), 1e-9)


def seen_speed(
    position: np.ndarray, velocity: np.ndarray, stature: float, up: np.ndarray = Y_UP, sight_scale: float = 0.0
) -> float:
    """Horizontal speed (statures/s) of hips at ``position`` (camera frame, the camera at the
    origin) moving at ``velocity``, with the travel along the line of sight discounted.

    A camera fixes where a person is across its rays to the pixel but their depth only through
    their apparent size: the depth's error is about 1/a times the sideways one, ``a`` = stature /
    distance the person's angular size. Travel along the line of sight is therefore shrunk by
    ``a² / (a² + sight_scale²)`` (a Wiener gain): near people keep all of it, a far person's
    wandering depth — which reads as running — is discounted. ``sight_scale`` 0 takes the
    velocity as it is.

    Examples
    --------
    >>> up = np.array([0.0, -1.0, 0.0])
    >>> round(seen_speed(np.array([0.0, 0, 10]), np.array([0.0, 0, 3.5]), 1.75, up), 2)
    2.0
    >>> round(seen_speed(np.array([0.0, 0, 10]), np.array([0.0, 0, 3.5]), 1.75, up, 0.175), 2)
    1.0
    """
    # A vector's norm as math.sqrt(x.dot(x)), np.linalg.norm's own sum for a vector, without its
    # per-call cost (this runs a few times a frame).
    u = np.asarray(up, dtype=np.float64)
    u = u / math.sqrt(u.dot(u))
    v = np.asarray(velocity, dtype=np.float64)
    v = v - v.dot(u) * u
    if sight_scale > 0.0:
        p = np.asarray(position, dtype=np.float64)
        sight = p - p.dot(u) * u
        sight = sight / max(math.sqrt(sight.dot(sight)), 1e-9)
        angular = stature / max(math.sqrt(p.dot(p)), 1e-9)
        gain = angular**2 / (angular**2 + sight_scale**2)
        v = v - (1.0 - gain) * v.dot(sight) * sight
    return math.sqrt(v.dot(v)) / max(stature, 1e-9)
