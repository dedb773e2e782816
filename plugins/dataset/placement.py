"""Where the virtual camera stands: views, look-at, intrinsics and framing. Pure numpy.

A *view* is how the person's body is turned to the camera, as in paper 000's three view angles:
``front`` (azimuth 0°: the body faces the camera), ``left`` (+45°: the body turned to its own left)
and ``right`` (−45°: turned to its own right); any azimuth in degrees is accepted too. The person's
facing direction is the mean of its pelvis heading over the rendered frames.
"""

from __future__ import annotations

import numpy as np

from plugins.messages import Camera

UP = np.array([0.0, 1.0, 0.0])

VIEW_AZIMUTHS: dict[str, float] = {"front": 0.0, "left": 45.0, "right": -45.0}
"""Azimuth in degrees of each named view: the person's turn from facing the camera, + to its left."""


def view_azimuth(view: str | float) -> float:
    """Degrees of a view name (``front``, ``left``, ``right``) or of a number (or numeric string)."""
    if isinstance(view, str) and view in VIEW_AZIMUTHS:
        return VIEW_AZIMUTHS[view]
    try:
        return float(view)
    except ValueError:
        raise ValueError(
            f"unknown view '{view}' (expected front, left, right or an azimuth in degrees)"
        ) from None


def view_label(azimuth_deg: float) -> str:
    """The named view within 22.5° of an azimuth, or ``other``."""
    wrapped = (azimuth_deg + 180.0) % 360.0 - 180.0
    name, centre = min(VIEW_AZIMUTHS.items(), key=lambda item: abs(item[1] - wrapped))
    return name if abs(centre - wrapped) <= 22.5 else "other"


def look_at(eye: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World→camera rotation and translation (OpenCV axes: x right, y down, z ahead) of a camera
    at ``eye`` looking at ``target``, its image x axis horizontal (y-up world)."""
    forward = np.asarray(target, dtype=np.float64) - np.asarray(eye, dtype=np.float64)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, UP)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rotation = np.stack([right, down, forward])
    return rotation, -rotation @ np.asarray(eye, dtype=np.float64)


def intrinsics(size: tuple[int, int], fov_deg: float) -> tuple[float, float, float, float]:
    """``fx, fy, cx, cy`` of square pixels with a vertical field of view ``fov_deg``, the
    principal point at the image centre (pixel centres at integers, so ``cx = (W − 1) / 2``)."""
    width, height = size
    f = (height / 2.0) / np.tan(np.deg2rad(fov_deg) / 2.0)
    return f, f, (width - 1) / 2.0, (height - 1) / 2.0


def camera_direction(heading: np.ndarray, azimuth_deg: float) -> np.ndarray:
    """Unit horizontal vector from the person towards the camera.

    The person's forward ``heading`` turned by −azimuth about the vertical: a person turned
    left by ``a`` sees the camera ``a`` to its right.
    """
    heading = np.asarray(heading, dtype=np.float64)
    left = np.cross(UP, heading)
    a = np.deg2rad(azimuth_deg)
    return np.cos(a) * heading - np.sin(a) * left


def mean_heading(headings: np.ndarray) -> np.ndarray:
    """The mean of unit horizontal headings ``(T, 3)``, renormalised (+x when they cancel)."""
    mean = np.asarray(headings, dtype=np.float64).mean(axis=0)
    mean[1] = 0.0
    norm = np.linalg.norm(mean)
    return mean / norm if norm > 1e-6 else np.array([1.0, 0.0, 0.0])


def frame_cameras(
    joints_world: np.ndarray,
    direction: np.ndarray,
    *,
    size: tuple[int, int],
    fov_deg: float,
    elevation_deg: float,
    distance: float,
    follow: np.ndarray | None = None,
    margin: float = 0.06,
) -> tuple[list[Camera], float]:
    """One camera per frame keeping every given joint in the picture.

    Parameters
    ----------
    joints_world : ndarray, shape (T, N, 3)
        Every point that must stay framed (all joints of all people), world y-up metres.
    direction : ndarray, shape (3,)
        Horizontal unit vector from the scene towards the camera.
    size, fov_deg, elevation_deg : the image size (W, H), vertical field of view and the
        camera's elevation above the horizontal, degrees.
    distance : float
        The camera's least distance to its target; it backs away along its line of sight until
        every point lies ``margin`` (a fraction of the image) inside the picture.
    follow : ndarray, shape (T, 3), optional
        ``None`` for a still camera aimed at the centre of the points' bounding box over all
        frames; else the camera translates with these points horizontally (the person's root),
        keeping its height.

    Returns
    -------
    cameras : list of Camera
    distance : float
        The distance used.
    """
    points = np.asarray(joints_world, dtype=np.float64)
    frames = points.shape[0]
    low, high = points.reshape(-1, 3).min(axis=0), points.reshape(-1, 3).max(axis=0)
    centre = (low + high) / 2.0
    if follow is None:
        targets = np.broadcast_to(centre, (frames, 3)).copy()
    else:
        targets = np.asarray(follow, dtype=np.float64).copy()
        targets[:, 1] = centre[1]
    e = np.deg2rad(elevation_deg)
    back = np.cos(e) * np.asarray(direction, dtype=np.float64) + np.sin(e) * UP
    fx, fy, cx, cy = intrinsics(size, fov_deg)
    width, height = size
    lo = np.array([margin * width, margin * height])
    hi = np.array([(1 - margin) * width, (1 - margin) * height])
    for _ in range(60):
        cameras = []
        fits = True
        for t in range(frames):
            rotation, translation = look_at(targets[t] + distance * back, targets[t])
            camera = Camera(
                frame=t, width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy,
                rotation=rotation, translation=translation,
            )
            cameras.append(camera)
            local = camera.to_camera(points[t])
            if fits and (np.any(local[:, 2] <= 0.1) or np.any(
                (camera.project(local) < lo) | (camera.project(local) > hi)
            )):
                fits = False
        if fits:
            return cameras, distance
        distance *= 1.08
    raise ValueError("cannot frame the scene: the points do not fit at any camera distance")

