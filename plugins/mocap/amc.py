"""Acclaim ASF/AMC, the format of the CMU motion-capture database.

The ASF file is the skeleton: per bone a ``direction`` and ``length`` (in world axes at rest), an
``axis`` (the orientation C of the bone's local frame, Euler angles about fixed axes in the given
order) and its ``dof``; the AMC file gives per frame the root's translation and rotation and each
bone's dof values. A bone's world rotation is ``W_b = W_parent · C · M · C⁻¹`` with M the dof
rotation about fixed axes in the dof order, and its end is ``start + length · W_b · direction``
(Acclaim's definition, as the CMU database documents it).

Here each bone is a skeleton joint at the bone's start whose rotation relative to its parent is
``C · M · C⁻¹``; the child's offset is the parent bone's ``length · direction``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from plugins.mocap import quaternion as quat
from plugins.mocap.motion import Motion, Skeleton

INCH = 0.0254

MARKER_BONES: dict[str, tuple[str, float]] = {
    "pelvis": ("root", 0.0),
    "neck": ("lowerneck", 0.0),
    "head": ("head", 0.5),
    **{
        f"{joint}_{side}": (f"{side}{bone}", 0.0)
        for side in ("l", "r")
        for joint, bone in (
            ("hip", "femur"), ("knee", "tibia"), ("ankle", "foot"),
            ("shoulder", "humerus"), ("elbow", "radius"),
        )
    },
    "wrist_l": ("lradius", 1.0),
    "wrist_r": ("rradius", 1.0),
}
"""Design joint → (bone, fraction along the bone from its start): CMU's bone names."""


def _fixed_axes(angles: np.ndarray, order: str) -> np.ndarray:
    """Quaternions of rotations about fixed axes applied in ``order`` (``XYZ``: X first)."""
    return quat.from_euler(np.asarray(angles)[..., ::-1], order[::-1])


def _sections(text: str) -> dict[str, list[list[str]]]:
    sections: dict[str, list[list[str]]] = {}
    current: list[list[str]] | None = None
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith(":"):
            key, *rest = line[1:].split()
            current = sections.setdefault(key.lower(), [])
            if rest:
                current.append(rest)
        elif current is not None:
            current.append(line.replace("(", " ").replace(")", " ").split())
    return sections


def load_asf_amc(
    asf: str | os.PathLike[str],
    amc: str | os.PathLike[str],
    *,
    action: str,
    fps: float = 120.0,
    scale: float | None = None,
    name: str | None = None,
) -> Motion:
    """Load an ASF skeleton and an AMC motion.

    Parameters
    ----------
    asf, amc : path-like
    action : str
        The clip's action label.
    fps : float
        Frame rate (AMC files do not say it; the CMU database is captured at 120 Hz).
    scale : float, optional
        Metres per file unit; by default from the ASF's ``:units length`` (lengths are
        ``value / length`` inches, as in the CMU database).
    name : str, optional
        The clip's name (default: the AMC file's stem).

    Raises
    ------
    ValueError
        For files that do not parse, a bone dof that is not a rotation, or a bone the
        design's joints need that the skeleton lacks.
    """
    asf, amc = Path(asf), Path(amc)
    sections = _sections(asf.read_text())
    if "bonedata" not in sections or "hierarchy" not in sections:
        raise ValueError(f"'{asf}' is not an ASF skeleton (no :bonedata or :hierarchy)")
    units = {row[0].lower(): row[1] for row in sections.get("units", []) if len(row) >= 2}
    degrees = units.get("angle", "deg").lower().startswith("deg")
    if scale is None:
        scale = INCH / float(units.get("length", 1.0))
    root = {row[0].lower(): row[1:] for row in sections.get("root", [])}
    root_order = [c.lower() for c in root.get("order", ["tx", "ty", "tz", "rx", "ry", "rz"])]
    root_axis_order = root.get("axis", ["XYZ"])[0].upper()

    bones: dict[str, dict[str, list[str]]] = {}
    current: dict[str, list[str]] = {}
    for row in sections["bonedata"]:
        if row[0] == "begin":
            current = {}
        elif row[0] == "end":
            bones[current["name"][0]] = current
        elif row[0] in ("id", "name", "direction", "length", "axis", "dof"):
            current[row[0]] = row[1:]
    parent_of: dict[str, str] = {}
    for row in sections["hierarchy"]:
        if row[0] in ("begin", "end"):
            continue
        for child in row[1:]:
            parent_of[child] = row[0]

    names = ["root"]
    queue = ["root"]
    while queue:
        bone = queue.pop(0)
        children = [c for c, p in parent_of.items() if p == bone]
        names.extend(children)
        queue.extend(children)
    index = {n: i for i, n in enumerate(names)}
    parents = [-1] + [index[parent_of[n]] for n in names[1:]]
    to_radians = np.pi / 180.0 if degrees else 1.0

    def bone_vector(bone: str) -> np.ndarray:
        if bone == "root":
            return np.zeros(3)
        data = bones[bone]
        direction = np.array([float(v) for v in data["direction"]])
        return direction / np.linalg.norm(direction) * float(data["length"][0]) * scale

    offsets = np.array([bone_vector(names[p]) if p >= 0 else np.zeros(3) for p in parents])
    frames = _read_amc(amc)
    count = len(frames)
    rotations = np.zeros((count, len(names), 4))
    rotations[..., 0] = 1.0
    root_position = np.zeros((count, 3))

    root_values = np.array([f.get("root", [0.0] * len(root_order)) for f in frames])
    translation_columns = [root_order.index(c) for c in ("tx", "ty", "tz")]
    root_position[:] = root_values[:, translation_columns] * scale
    rotation_columns = [root_order.index(f"r{axis.lower()}") for axis in root_axis_order]
    root_c = _fixed_axes(
        np.array([float(v) for v in root.get("orientation", ["0", "0", "0"])]) * to_radians,
        "XYZ",
    )
    root_m = _fixed_axes(root_values[:, rotation_columns] * to_radians, root_axis_order)
    rotations[:, 0] = quat.multiply(quat.multiply(root_c, root_m), quat.conjugate(root_c))

    for j, bone in enumerate(names[1:], start=1):
        data = bones[bone]
        axis_values = data.get("axis", ["0", "0", "0", "XYZ"])
        c = _fixed_axes(np.array([float(v) for v in axis_values[:3]]) * to_radians, axis_values[3])
        dofs = [d.lower() for d in data.get("dof", [])]
        if not dofs:
            continue
        unsupported = [d for d in dofs if d not in ("rx", "ry", "rz")]
        if unsupported:
            raise ValueError(f"'{asf}': bone '{bone}' has dof {unsupported[0]}; only rotations are read")
        values = np.array([f.get(bone, [0.0] * len(dofs)) for f in frames]) * to_radians
        if values.shape[1] != len(dofs):
            raise ValueError(f"'{amc}': bone '{bone}' has {values.shape[1]} values, not {len(dofs)}")
        m = _fixed_axes(values, "".join(d[1] for d in dofs).upper())
        rotations[:, j] = quat.multiply(quat.multiply(c, m), quat.conjugate(c))

    markers = {}
    for design, (bone, fraction) in MARKER_BONES.items():
        if bone not in index:
            raise ValueError(f"'{asf}' has no bone '{bone}' for the {design} joint")
        markers[design] = (index[bone], fraction * bone_vector(bone))
    return Motion(
        skeleton=Skeleton(tuple(names), tuple(parents), offsets, markers),
        root_position=root_position,
        rotations=quat.normalise(rotations),
        frame_time=1.0 / fps,
        action=action,
        name=name or amc.stem,
    )


def _read_amc(path: Path) -> list[dict[str, list[float]]]:
    frames: list[dict[str, list[float]]] = []
    for raw in path.read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line or line.startswith(":"):
            continue
        words = line.split()
        if len(words) == 1 and words[0].isdigit():
            frames.append({})
        elif frames:
            try:
                frames[-1][words[0]] = [float(v) for v in words[1:]]
            except ValueError as error:
                raise ValueError(f"'{path}': bad line '{line}'") from error
        else:
            raise ValueError(f"'{path}': values before the first frame number")
    if not frames:
        raise ValueError(f"'{path}' holds no frames")
    return frames
