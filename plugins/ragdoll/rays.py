"""Rays from the virtual camera through body-part hints, which of them to follow, and their forces.

Paper 001, Sec. 2 and Fig. 3: each 2D hint becomes a 3D ray from the camera centre; per frame a
subset is chosen (one head, two feet, one torso, ...) — the closer a ray to the ragdoll's matching
body and the higher its reliability, the likelier it joins; each chosen ray pulls the centre of mass
``c`` of its bodies toward the nearest point ``p`` on the ray, with a force proportional to
``|p − c|``. Everything here is in the camera frame (OpenCV axes, metres; the centre at the origin).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from plugins.messages import Camera
from plugins.ragdoll.body import BODY_INDEX, BODY_SPECS, JOINT_BODY

ASSUMED_FOCAL = 1.0
"""Focal length, in image widths, of the camera assumed when none is given (≈ 53° field of view)."""


def assumed_camera(width: int, height: int, focal: float = ASSUMED_FOCAL) -> Camera:
    """An upright pinhole camera at the world origin for an image of ``width`` × ``height``.

    On real video the intrinsics are unknown; the principal point is the image centre and the focal
    length ``focal`` image widths. World y-up becomes camera y-down and the camera looks along world
    −z, so the rotation is diag(1, −1, −1).
    """
    f = focal * width
    return Camera(
        width=width, height=height, fx=f, fy=f, cx=width / 2.0, cy=height / 2.0,
        rotation=np.diag([1.0, -1.0, -1.0]), translation=np.zeros(3),
    )


def camera_up(camera: Camera) -> np.ndarray:
    """World up (+y) expressed in the camera frame."""
    return np.asarray(camera.rotation, dtype=np.float64) @ np.array([0.0, 1.0, 0.0])


def nearest_point_on_ray(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """The point of each ray (from the origin, unit ``directions``) nearest to each of ``points``.

    ``p = max(0, c·d) d``: rays start at the camera centre, so points behind it map to the centre.

    Parameters
    ----------
    points : (..., 3) array
    directions : (..., 3) array of unit vectors (broadcast against ``points``)

    Returns
    -------
    (..., 3) array

    Examples
    --------
    >>> nearest_point_on_ray(np.array([1.0, 2.0, 5.0]), np.array([0.0, 0.0, 1.0]))
    array([0., 0., 5.])
    """
    c = np.asarray(points, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    along = np.maximum((c * d).sum(axis=-1, keepdims=True), 0.0)
    return along * d


def ray_distance(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Distance (...,) from each point to its ray (see :func:`nearest_point_on_ray`)."""
    # np.linalg.norm's sum of squares, without its per-call cost (a frame scores every hint).
    across = nearest_point_on_ray(points, directions) - points
    return np.sqrt((across * across).sum(axis=-1))


def ray_force(centres: np.ndarray, directions: np.ndarray, gain: float | np.ndarray) -> np.ndarray:
    """The ray force of paper 001, Fig. 3: ``gain · (p − c)``, ``p`` the ray's point nearest ``c``.

    Directed from the centre of mass ``c`` of a ray's bodies toward the ray, its length
    proportional to ``|p − c|``.

    Parameters
    ----------
    centres : (..., 3) array
        Centres of mass ``c`` of the bodies each ray pulls.
    directions : (..., 3) array
        Unit ray directions from the camera centre.
    gain : float or (...,) array
        Stiffness (N/m; pass mass × an acceleration gain for a mass-independent response).

    Returns
    -------
    (..., 3) array of forces.
    """
    c = np.asarray(centres, dtype=np.float64)
    g = np.asarray(gain, dtype=np.float64)[..., None]
    return g * (nearest_point_on_ray(c, directions) - c)


@dataclass(frozen=True)
class Anchor:
    """What a hint of one part name pulls: ``bodies`` (force shared by mass) and the point ``c``.

    ``joint`` names the joint position used as ``c`` (its two adjacent bodies share the force);
    without one, ``c`` is the bodies' centre of mass.
    """

    name: str
    bodies: tuple[int, ...]
    joint: str | None = None


def _anchors() -> dict[str, Anchor]:
    b = BODY_INDEX
    out = {
        "head": Anchor("head", (b["head"],)),
        "torso": Anchor("torso", (b["pelvis"], b["spine"])),
    }
    for joint, child in JOINT_BODY.items():
        parent = BODY_SPECS[b[child]].parent
        assert parent is not None
        out[joint] = Anchor(joint, (b[parent], b[child]), joint=joint)
    # A hand or foot hint marks where the limb ends — the simulated detector puts it on the wrist
    # or ankle, a silhouette on the limb's tip — not the centre of the ragdoll's hand or foot box,
    # which sits 8–10 cm beyond. Pulling that centre onto a wrist hint shortens the arm by as much
    # and bends the elbow; the end joint is the point every skeleton has.
    for side in ("l", "r"):
        for part, joint in (("hand", "wrist"), ("foot", "ankle")):
            end = out[f"{joint}_{side}"]
            out[f"{part}_{side}"] = Anchor(f"{part}_{side}", end.bodies, joint=end.joint)
    return out


ANCHORS: dict[str, Anchor] = _anchors()
"""Every hint name the ragdoll follows, with the bodies its ray pulls (a torso ray: pelvis, spine)."""

SLOTS: tuple[str, ...] = tuple(ANCHORS)
"""One ray per slot per frame: one head, one torso, two hands, two feet, one per joint."""


def _swap_side(name: str) -> str:
    if name.endswith("_l"):
        return name[:-2] + "_r"
    if name.endswith("_r"):
        return name[:-2] + "_l"
    return name


def ray_scores(
    anchor_points: np.ndarray,
    slot_names: tuple[str, ...] | list[str],
    directions: np.ndarray,
    names: list[str],
    reliability: np.ndarray,
    sigma: float,
    swap_sides: bool = True,
) -> np.ndarray:
    """Score (S×R) of ray r for slot s: ``reliability · exp(−d² / 2σ²)``, d the slot's distance.

    A ray only scores for slots of its own name, and with ``swap_sides`` also for the other side's
    (``foot_l`` may serve ``foot_r``: paper 001 reports left and right mixed up by the detector).
    Other pairs score −inf.
    """
    # Only the allowed pairs (one or two slots per ray) are scored, not every slot × ray.
    slot, ray = _allowed_pairs(tuple(slot_names), tuple(names), swap_sides)
    d = ray_distance(np.asarray(anchor_points).take(slot, axis=0), np.asarray(directions).take(ray, axis=0))
    out = np.full((len(slot_names), len(names)), -np.inf)
    out[slot, ray] = np.asarray(reliability, dtype=np.float64).take(ray) * np.exp(-0.5 * (d / sigma) ** 2)
    return out


@functools.lru_cache(maxsize=256)
def _allowed_pairs(
    slot_names: tuple[str, ...], names: tuple[str, ...], swap_sides: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(slot, ray) index pairs a ray may serve (see :func:`ray_scores`); a person's hint names
    repeat from frame to frame, so they are worked out once per name list."""
    index = {name: i for i, name in enumerate(slot_names)}
    own = [index.get(n, -1) for n in names]
    other = [index.get(_swap_side(n), -1) if swap_sides else -1 for n in names]
    slot = np.array(own + other, dtype=np.int64)
    ray = np.tile(np.arange(len(names)), 2)
    keep = slot >= 0
    slot, ray = slot[keep], ray[keep]
    slot.setflags(write=False)
    ray.setflags(write=False)
    return slot, ray


def choose_rays(scores: np.ndarray, min_score: float = 0.0) -> np.ndarray:
    """The ray subset: for each slot the index of its ray, or −1 (greedy best-first, one use each).

    Pairs are taken best score first; each slot and each ray is used at most once, so three foot
    hints give the two feet the two best-fitting rays.

    Examples
    --------
    >>> choose_rays(np.array([[0.9, 0.8], [0.7, 0.1]]))
    array([0, 1])
    """
    given = np.asarray(scores, dtype=np.float64)
    if given.size == 0:
        return np.full(given.shape[0], -1, dtype=np.int64)
    s = np.where(given >= min_score, given, -np.inf)
    if (np.isfinite(s).sum(axis=0) <= 1).all():
        # No ray may serve two slots (the usual case: each hint's name is one slot's), so slots
        # never compete and the greedy order is moot: each takes its best ray.
        return np.where(np.isfinite(s.max(axis=1)), s.argmax(axis=1), -1)
    out = np.full(s.shape[0], -1, dtype=np.int64)
    for _ in range(min(s.shape)):
        flat = int(np.argmax(s))
        slot, ray = divmod(flat, s.shape[1])
        if not np.isfinite(s[slot, ray]):
            break
        out[slot] = ray
        s[slot, :] = -np.inf
        s[:, ray] = -np.inf
    return out


def travel_turn(forward: np.ndarray, velocity: np.ndarray, up: np.ndarray, max_turn: float) -> float:
    """The turn (radians, about ``up``, at most ``max_turn`` either way) from ``forward`` toward the
    horizontal part of ``velocity``: people walk and run the way they face.

    Examples
    --------
    >>> round(travel_turn(np.array([0.0, 0, 1]), np.array([1.0, 0, 1]), np.array([0.0, 1, 0]), 1.0), 4)
    0.7854
    >>> travel_turn(np.array([0.0, 0, 1]), np.array([-1.0, 0, 0]), np.array([0.0, 1, 0]), 0.2)
    -0.2
    """
    u = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    f = np.asarray(forward, dtype=np.float64)
    v = np.asarray(velocity, dtype=np.float64)
    f = f - np.dot(f, u) * u
    v = v - np.dot(v, u) * u
    angle = float(np.arctan2(np.dot(u, np.cross(f, v)), np.dot(f, v)))
    return float(np.clip(angle, -max_turn, max_turn))


def initial_depth(apparent_height_px: float, focal_px: float, stature_m: float) -> float:
    """Depth of a person of ``stature_m`` who appears ``apparent_height_px`` tall (pinhole)."""
    return focal_px * stature_m / max(apparent_height_px, 1.0)


def initial_pelvis(
    camera: Camera,
    pixels: np.ndarray,
    box: tuple[float, float, float, float] | None,
    stature_m: float,
    default_depth: float,
) -> np.ndarray:
    """Where to start a new ragdoll: its pelvis joint in the camera frame.

    Depth along the ray is unobserved; it comes from the person's apparent height (the box's, or
    the vertical spread of the hints, head centre to ankle being ≈ 0.9 of stature) and the focal
    length. The pelvis sits 0.425 of the apparent height below the top (pelvis at 0.575 H [Winter]).
    """
    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if box is not None and box[3] > 1.0:
        x, y, w, h = box
        centre = np.array([x + 0.5 * w, y + 0.425 * h])
        depth = initial_depth(h, camera.fy, stature_m)
    elif len(px):
        spread = float(px[:, 1].max() - px[:, 1].min()) / 0.9
        centre = np.array([px[:, 0].mean(), px[:, 1].min() + 0.425 * spread])
        depth = initial_depth(spread, camera.fy, stature_m) if spread > 10.0 else default_depth
    else:
        centre = np.array([camera.cx, camera.cy])
        depth = default_depth
    direction = camera.ray(centre[None, :])[0]
    return direction * depth / direction[2]
