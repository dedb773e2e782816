"""A pinhole camera: intrinsics and the world-to-camera transform (OpenCV axes: x right, y down, z ahead)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from workbench.messages import ArrayOf, Message


class Camera(Message):
    """Intrinsics in pixels; ``rotation`` (3×3) and ``translation`` (3) map world points to camera
    points as ``X_cam = rotation @ X_world + translation``. World axes are y-up, metres."""

    type_name: ClassVar[str] = "motion.Camera"
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    rotation: ArrayOf("float64", shape="3×3")  # type: ignore[valid-type]
    translation: ArrayOf("float64", shape="3")  # type: ignore[valid-type]

    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """World points (N×3) in the camera frame (N×3)."""
        return np.asarray(points_world) @ self.rotation.T + self.translation

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """Camera-frame points (N×3) to pixels (N×2)."""
        p = np.asarray(points_camera, dtype=np.float64)
        return np.stack([self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy], axis=1)

    def ray(self, pixels: np.ndarray) -> np.ndarray:
        """Unit directions (N×3, camera frame) of the rays through pixels (N×2)."""
        px = np.asarray(pixels, dtype=np.float64)
        d = np.stack([(px[:, 0] - self.cx) / self.fx, (px[:, 1] - self.cy) / self.fy, np.ones(len(px))], axis=1)
        return d / np.linalg.norm(d, axis=1, keepdims=True)
