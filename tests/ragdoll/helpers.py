"""Shared test helpers: similarity-aligned MPJPE and synthetic joint clips."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from plugins.ragdoll.body import JOINT_INDEX, rest_joints


def procrustes_mpjpe(truth: np.ndarray, estimate: np.ndarray) -> float:
    """Mean joint error after the best similarity transform of ``estimate`` onto ``truth``."""
    a = truth - truth.mean(0)
    b = estimate - estimate.mean(0)
    u, s, vt = np.linalg.svd(b.T @ a)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ d @ vt
    scale = float((s * np.diag(d)).sum() / (b**2).sum())
    return float(np.linalg.norm(a - scale * b @ rotation, axis=1).mean())


def swing(joints: np.ndarray, pivot: str, chain: list[str], angle: float, axis=(1.0, 0.0, 0.0)) -> None:
    """Rotate the joints of ``chain`` about joint ``pivot`` (in place)."""
    r = Rotation.from_rotvec(np.asarray(axis) * angle).as_matrix()
    origin = joints[JOINT_INDEX[pivot]].copy()
    idx = [JOINT_INDEX[n] for n in chain]
    joints[idx] = (joints[idx] - origin) @ r.T + origin


def synthetic_clip(kind: str, frames: int = 60, height: float = 1.7) -> np.ndarray:
    """(T, 15, 3) joints, world y-up metres: ``stride`` swings legs and arms, ``reach`` raises arms."""
    out = []
    for t in np.linspace(0.0, 2.0 * np.pi, frames, endpoint=False):
        j = rest_joints() * height
        if kind == "stride":
            a = 0.5 * np.sin(t)
            swing(j, "hip_l", ["knee_l", "ankle_l"], -a)
            swing(j, "hip_r", ["knee_r", "ankle_r"], a)
            swing(j, "shoulder_l", ["elbow_l", "wrist_l"], a)
            swing(j, "shoulder_r", ["elbow_r", "wrist_r"], -a)
        else:
            a = 1.2 + 0.4 * np.sin(t)
            swing(j, "shoulder_l", ["elbow_l", "wrist_l"], a, axis=(0.0, 0.0, 1.0))
            swing(j, "shoulder_r", ["elbow_r", "wrist_r"], -a, axis=(0.0, 0.0, 1.0))
        out.append(j)
    return np.array(out)
