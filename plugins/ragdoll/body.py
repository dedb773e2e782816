"""The ragdoll's body: 17 rigid bodies, their sizes from a stature, their joints and ranges of motion.

Paper 001 (Fig. 1) labels the bodies head (0), spine (1), pelvis (2), and left/right upper arm (3),
lower arm (4), hand (5), upper leg (6), lower leg (7), foot (8) and shoulder (9); :data:`BODIES`
keeps that order. Both physics backends build from this one description, so an A/B of pybullet
against pymunk differs only in the simulation.

Geometry is given in the person's own frame: ``x`` to the person's left, ``y`` up, ``z`` forward,
in units of stature, origin on the floor between the feet.

References
----------
.. [Winter] D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed., Wiley 2009,
   Fig. 4.1 (segment lengths as fractions of height H) and Table 4.1 (segment mass fractions).
.. [AAOS] American Academy of Orthopaedic Surgeons, *Joint Motion: Method of Measuring and
   Recording*, 1965 (average ranges of motion, also tabulated by Soucie et al., Haemophilia 17,
   2011).
.. [Ludewig] P. M. Ludewig et al., "Motion of the shoulder complex during multiplanar humeral
   elevation", J. Bone Joint Surg. Am. 91, 2009 (sternoclavicular ranges).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plugins.messages import JOINTS

BODIES: tuple[str, ...] = (
    "head", "spine", "pelvis",
    "upper_arm_l", "upper_arm_r", "lower_arm_l", "lower_arm_r", "hand_l", "hand_r",
    "upper_leg_l", "upper_leg_r", "lower_leg_l", "lower_leg_r", "foot_l", "foot_r",
    "shoulder_l", "shoulder_r",
)
"""The 17 rigid bodies, in the order of the paper's Fig. 1."""

BODY_INDEX = {name: i for i, name in enumerate(BODIES)}
JOINT_INDEX = {name: i for i, name in enumerate(JOINTS)}

# Rest positions of the 15 joints, fractions of stature [Winter]: acromion 0.818 H, chin 0.870 H,
# upper arm 0.186 H, forearm 0.146 H, knee 0.285 H, ankle 0.039 H, biacromial width 0.259 H.
_REST_JOINTS = {
    "head": (0.0, 0.935, 0.0),
    "neck": (0.0, 0.830, 0.0),
    "shoulder_l": (0.129, 0.818, 0.0),
    "elbow_l": (0.129, 0.632, 0.0),
    "wrist_l": (0.129, 0.486, 0.0),
    "pelvis": (0.0, 0.575, 0.0),
    "hip_l": (0.056, 0.530, 0.0),
    "knee_l": (0.056, 0.285, 0.0),
    "ankle_l": (0.056, 0.039, 0.0),
}


def _mirror(name: str) -> str:
    if name.endswith("_l"):
        return name[:-2] + "_r"
    if name.endswith("_r"):
        return name[:-2] + "_l"
    return name


def rest_joints() -> np.ndarray:
    """The 15 joint positions (JOINTS order) of the standing rest pose, in units of stature."""
    out = np.empty((len(JOINTS), 3))
    for i, name in enumerate(JOINTS):
        if name in _REST_JOINTS:
            out[i] = _REST_JOINTS[name]
        else:
            x, y, z = _REST_JOINTS[_mirror(name)]
            out[i] = (-x, y, z)
    return out


@dataclass(frozen=True)
class Dof:
    """One rotational degree of freedom: ``axis`` in the parent's frame, range in degrees.

    Positive angles turn by the right-hand rule about ``axis``; the axes are chosen so that
    positive is flexion, abduction, elevation, dorsiflexion or inversion.
    """

    motion: str
    axis: tuple[float, float, float]
    lower_deg: float
    upper_deg: float


@dataclass(frozen=True)
class BodySpec:
    """One rigid body: its parent, the joint (a point, units of stature) it hangs from, its shape."""

    name: str
    parent: str | None
    joint_point: tuple[float, float, float]
    centre: tuple[float, float, float]
    shape: str  # "capsule" (radius, along `axis`), "sphere" (radius) or "box" (half extents)
    size: tuple[float, ...]
    axis: tuple[float, float, float]
    mass_fraction: float
    dofs: tuple[Dof, ...]


# Ranges of motion for the person's left side [AAOS]; the right side mirrors them. A 3-DOF joint
# turns about its axes in the order listed; the twist about the limb sits in the middle so that
# the chain's gimbal lock (middle angle ±90°) falls at or beyond the range's ends, not at an arm
# held out sideways or forward.
_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
_NX, _NY, _NZ = (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)
_LEFT_DOFS: dict[str, tuple[Dof, ...]] = {
    # thoracolumbar spine: flexion 80, extension 25, lateral bending 35, rotation 45
    "spine": (Dof("flexion", _X, -25, 80), Dof("rotation", _Y, -45, 45), Dof("lateral", _NZ, -35, 35)),
    # cervical spine: flexion 45, extension 45, lateral bending 45, rotation 60
    "head": (Dof("flexion", _X, -45, 45), Dof("rotation", _Y, -60, 60), Dof("lateral", _NZ, -45, 45)),
    # sternoclavicular: elevation 30, depression 10, protraction/retraction 15 [Ludewig]
    "shoulder_l": (Dof("elevation", _Z, -10, 30), Dof("protraction", _NY, -15, 15)),
    # glenohumeral: flexion 180, extension 60, abduction 180, internal 70, external rotation 90
    "upper_arm_l": (
        Dof("flexion", _NX, -60, 180), Dof("rotation", _NY, -90, 70), Dof("abduction", _Z, -30, 180),
    ),
    # elbow: flexion 0..150
    "lower_arm_l": (Dof("flexion", _NX, 0, 150),),
    # wrist: flexion 80, extension 70, radial deviation 20, ulnar deviation 30
    "hand_l": (Dof("flexion", _NX, -70, 80), Dof("deviation", _Z, -30, 20)),
    # hip: flexion 120, extension 30, abduction 45, adduction 30, rotation 45 each way
    "upper_leg_l": (
        Dof("flexion", _NX, -30, 120), Dof("rotation", _NY, -45, 45), Dof("abduction", _Z, -30, 45),
    ),
    # knee: flexion 0..135 (the shank swings back, hence +x)
    "lower_leg_l": (Dof("flexion", _X, 0, 135),),
    # ankle: dorsiflexion 20, plantar flexion 50, inversion 35, eversion 15
    "foot_l": (Dof("dorsiflexion", _NX, -50, 20), Dof("inversion", _NZ, -15, 35)),
}


def _mirror_axis(axis: tuple[float, float, float]) -> tuple[float, float, float]:
    # A rotation axis is a pseudovector: reflecting x -> -x maps (ax, ay, az) to (ax, -ay, -az).
    return (axis[0], -axis[1], -axis[2])


def _dofs(name: str) -> tuple[Dof, ...]:
    if name in _LEFT_DOFS:
        return _LEFT_DOFS[name]
    return tuple(
        Dof(d.motion, _mirror_axis(d.axis), d.lower_deg, d.upper_deg) for d in _LEFT_DOFS[_mirror(name)]
    )


def _left_specs() -> list[BodySpec]:
    j = _REST_JOINTS
    hand_half = 0.054  # hand length 0.108 H [Winter]
    foot = (0.0275, 0.0195, 0.076)  # half of width 0.055 H, ankle height 0.039 H, length 0.152 H
    sc = (0.020, 0.818, 0.0)  # sternoclavicular joint
    return [
        BodySpec("head", "spine", j["neck"], j["head"], "sphere", (0.065,), _Y, 0.081, _dofs("head")),
        BodySpec(
            "spine", "pelvis", j["pelvis"], (0.0, 0.7025, 0.0), "capsule", (0.07,), _Y,
            0.335, _dofs("spine"),
        ),
        BodySpec("pelvis", None, j["pelvis"], (0.0, 0.545, 0.0), "box", (0.095, 0.045, 0.06), _Y, 0.142, ()),
        BodySpec(
            "shoulder_l", "spine", sc, (0.0745, 0.818, 0.0), "capsule", (0.025,), _X,
            0.010, _dofs("shoulder_l"),
        ),
        BodySpec(
            "upper_arm_l", "shoulder_l", j["shoulder_l"], (0.129, 0.725, 0.0), "capsule", (0.03,), _Y,
            0.028, _dofs("upper_arm_l"),
        ),
        BodySpec(
            "lower_arm_l", "upper_arm_l", j["elbow_l"], (0.129, 0.559, 0.0), "capsule", (0.025,), _Y,
            0.016, _dofs("lower_arm_l"),
        ),
        BodySpec(
            "hand_l", "lower_arm_l", j["wrist_l"], (0.129, 0.486 - hand_half, 0.0), "box",
            (0.025, hand_half, 0.0125), _Y, 0.006, _dofs("hand_l"),
        ),
        BodySpec(
            "upper_leg_l", "pelvis", j["hip_l"], (0.056, 0.4075, 0.0), "capsule", (0.045,), _Y,
            0.100, _dofs("upper_leg_l"),
        ),
        BodySpec(
            "lower_leg_l", "upper_leg_l", j["knee_l"], (0.056, 0.162, 0.0), "capsule", (0.035,), _Y,
            0.0465, _dofs("lower_leg_l"),
        ),
        BodySpec(
            "foot_l", "lower_leg_l", j["ankle_l"], (0.056, foot[1], 0.038), "box", foot, _Z,
            0.0145, _dofs("foot_l"),
        ),
    ]


def _build_specs() -> tuple[BodySpec, ...]:
    by_name: dict[str, BodySpec] = {}
    for spec in _left_specs():
        by_name[spec.name] = spec
        if spec.name.endswith("_l"):
            mirror = _mirror(spec.name)

            def flip(p: tuple[float, float, float]) -> tuple[float, float, float]:
                return (-p[0], p[1], p[2])

            by_name[mirror] = BodySpec(
                mirror, _mirror(spec.parent or ""), flip(spec.joint_point), flip(spec.centre),
                spec.shape, spec.size, spec.axis, spec.mass_fraction, _dofs(mirror),
            )
    return tuple(by_name[name] for name in BODIES)


BODY_SPECS: tuple[BodySpec, ...] = _build_specs()
"""The 17 bodies in :data:`BODIES` order; parents precede children in :data:`BUILD_ORDER`."""

BUILD_ORDER: tuple[int, ...] = tuple(
    BODY_INDEX[n] for n in (
        "pelvis", "spine", "head", "shoulder_l", "upper_arm_l", "lower_arm_l", "hand_l",
        "shoulder_r", "upper_arm_r", "lower_arm_r", "hand_r", "upper_leg_l", "lower_leg_l",
        "foot_l", "upper_leg_r", "lower_leg_r", "foot_r",
    )
)
"""Body indices in depth-first order from the pelvis (the root): parents before children, and the
order pybullet's multibody importer numbers links in, so link indices stay as built."""

JOINT_BODY: dict[str, str] = {
    "neck": "head", "pelvis": "spine",
    "shoulder_l": "upper_arm_l", "shoulder_r": "upper_arm_r",
    "elbow_l": "lower_arm_l", "elbow_r": "lower_arm_r",
    "wrist_l": "hand_l", "wrist_r": "hand_r",
    "hip_l": "upper_leg_l", "hip_r": "upper_leg_r",
    "knee_l": "lower_leg_l", "knee_r": "lower_leg_r",
    "ankle_l": "foot_l", "ankle_r": "foot_r",
}
"""For each joint (except ``head``), the body whose parent joint sits at it."""


def body_masses(total_mass: float) -> np.ndarray:
    """Mass of each body in kg (Winter's Table 4.1 fractions of ``total_mass``), BODIES order."""
    return np.array([s.mass_fraction for s in BODY_SPECS]) * total_mass


def stature(joints: np.ndarray) -> np.ndarray:
    """A stature proxy from 15 joints (…, 15, 3): head→neck→pelvis plus the mean hip→knee→ankle.

    The same proxy on the ragdoll and on a motion-capture pose gives the scale between them, so it
    needs no head top or sole, which neither the hints nor the captures mark reliably.
    """
    j = np.asarray(joints, dtype=np.float64)
    # The six bones at once, in as few numpy calls as the sum allows: for one pose, numpy's
    # per-call cost is the cost (np.linalg.norm and np.moveaxis were most of it).
    bones = j.take(_STATURE_FROM, axis=-2) - j.take(_STATURE_TO, axis=-2)
    lengths = np.sqrt((bones * bones).sum(axis=-1))
    # head + trunk + the mean of the legs' thigh + shin
    return lengths[..., :2].sum(axis=-1) + 0.5 * lengths[..., 2:].sum(axis=-1)


_STATURE_BONES = (
    ("head", "neck"), ("neck", "pelvis"), ("hip_l", "knee_l"), ("knee_l", "ankle_l"),
    ("hip_r", "knee_r"), ("knee_r", "ankle_r"),
)
_STATURE_FROM = np.array([JOINT_INDEX[a] for a, _ in _STATURE_BONES])
_STATURE_TO = np.array([JOINT_INDEX[b] for _, b in _STATURE_BONES])


def _centre_weights() -> np.ndarray:
    """W (17×15) with body centres ≈ W @ joints, fitted on the rest pose.

    Each body's centre is an affine combination of the joints it spans (weights sum to 1, so the map
    commutes with translation, rotation and scale); hand and foot extrapolate along the limb.
    """
    rest = rest_joints()
    i = JOINT_INDEX
    w = np.zeros((len(BODIES), len(JOINTS)))
    spans = {
        "head": ("head",), "spine": ("pelvis", "neck"), "pelvis": ("pelvis", "hip_l", "hip_r"),
    }
    for side in ("l", "r"):
        spans[f"shoulder_{side}"] = ("neck", f"shoulder_{side}")
        spans[f"upper_arm_{side}"] = (f"shoulder_{side}", f"elbow_{side}")
        spans[f"lower_arm_{side}"] = (f"elbow_{side}", f"wrist_{side}")
        spans[f"upper_leg_{side}"] = (f"hip_{side}", f"knee_{side}")
        spans[f"lower_leg_{side}"] = (f"knee_{side}", f"ankle_{side}")
    for b, spec in enumerate(BODY_SPECS):
        if spec.name in spans:
            names = spans[spec.name]
            w[b, [i[n] for n in names]] = 1.0 / len(names)
            continue
        # Hand and foot: centre = distal joint + t · (distal − proximal), t from the rest pose.
        side = spec.name[-1]
        prox, dist = (f"elbow_{side}", f"wrist_{side}") if "hand" in spec.name else (
            f"knee_{side}", f"ankle_{side}")
        limb = rest[i[dist]] - rest[i[prox]]
        t = float(np.dot(np.asarray(spec.centre) - rest[i[dist]], limb) / np.dot(limb, limb))
        w[b, i[dist]] = 1.0 + t
        w[b, i[prox]] = -t
    return w


CENTRE_WEIGHTS: np.ndarray = _centre_weights()
"""Body centres from joints: ``centres = CENTRE_WEIGHTS @ joints`` (17×15)."""


def body_centres(joints: np.ndarray) -> np.ndarray:
    """Approximate body centres (…, 17, 3) from 15 joint positions (…, 15, 3).

    Used for predicted centres of a motion-capture pose (paper 001, Fig. 4) and, on the ragdoll's
    own joints, so that a prediction equal to the ragdoll's pose exerts no force.
    """
    return np.einsum("bj,...jk->...bk", CENTRE_WEIGHTS, np.asarray(joints, dtype=np.float64))
