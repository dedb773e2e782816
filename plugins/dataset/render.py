"""Render pybullet's humanoid driven by a motion clip, with exact 2D/3D joint truth.

The scene lives in one pybullet DIRECT client for the whole clip (the humanoid is loaded once and
only re-posed each frame) and is drawn by the CPU TinyRenderer through a projection built from the
:class:`~plugins.messages.Camera` itself, so that the truth — the clip's forward kinematics projected
by that camera — and the pixels agree to a fraction of a pixel.

Looks: the head and hands are skin-coloured, the torso and arms wear a shirt, the pelvis and legs
trousers, the feet shoes; the floor is a flat grey, and behind it a plain backdrop or a seeded
texture. Optional: image noise, a skin-coloured ball moving about the person (a distractor for skin
and motion features) and a second person beside the first, each person's truth under its own id.

Visibility: a joint is visible when the pixel it projects to shows one of the body parts that meet
at it (segmentation mask) and that surface is no nearer the camera than the joint minus the part's
thickness (depth buffer); so a joint behind the torso, or behind the other limb, is not visible.
"""

from __future__ import annotations

import contextlib
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Literal

import cv2
import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient

from plugins.dataset.placement import (
    camera_direction,
    frame_cameras,
    mean_heading,
    view_azimuth,
    view_label,
)
from plugins.messages import JOINTS, Camera
from plugins.mocap import (
    Motion,
    humanoid_urdf_path,
    load_clip,
    pybullet_joint_states,
    read_urdf_text,
)

NEAR, FAR = 0.05, 60.0

Framing = Literal["full", "upper"]

UPPER_BODY_JOINTS: tuple[str, ...] = (
    "head", "neck", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r", "pelvis",
)
"""The joints an upper-body shot keeps in the picture (head to pelvis, both arms)."""
UPPER_BODY_DISTANCE = 1.0
"""Metres: where an upper-body shot's camera starts before backing away until the joints fit."""
UPPER_BODY_INDICES: tuple[int, ...] = tuple(JOINTS.index(name) for name in UPPER_BODY_JOINTS)

SKIN = (0.87, 0.64, 0.50)
OUTFITS: tuple[dict[str, tuple[float, float, float]], ...] = (
    {"shirt": (0.18, 0.32, 0.62), "trousers": (0.22, 0.22, 0.26), "shoes": (0.08, 0.06, 0.05)},
    {"shirt": (0.62, 0.16, 0.14), "trousers": (0.30, 0.27, 0.18), "shoes": (0.10, 0.10, 0.12)},
)
"""RGB of each person's clothes (person 0, person 1)."""

LINK_GARMENT = {
    "root": "trousers", "chest": "shirt", "neck": "skin",
    "right_shoulder": "shirt", "right_elbow": "shirt", "right_wrist": "skin",
    "left_shoulder": "shirt", "left_elbow": "shirt", "left_wrist": "skin",
    "right_hip": "trousers", "right_knee": "trousers", "right_ankle": "shoes",
    "left_hip": "trousers", "left_knee": "trousers", "left_ankle": "shoes",
}

JOINT_LINKS: dict[str, tuple[str, ...]] = {
    "head": ("neck",),
    "neck": ("neck", "chest"),
    "pelvis": ("root", "chest", "right_hip", "left_hip"),
    **{
        f"{joint}_{side[0]}": tuple(f"{side}_{link}" if link != "chest" and link != "root" else link
                                    for link in links)
        for side in ("left", "right")
        for joint, links in (
            ("shoulder", ("chest", "shoulder")), ("elbow", ("shoulder", "elbow")),
            ("wrist", ("elbow", "wrist")), ("hip", ("root", "hip")),
            ("knee", ("hip", "knee")), ("ankle", ("knee", "ankle")),
        )
    },
}
"""The humanoid links (body parts) that meet at each design joint."""

FLOOR_RGB = (0.55, 0.55, 0.52)
BACKDROP_BGR = (176, 170, 160)
DISTRACTOR_RADIUS = 0.07


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered frame and its truth.

    Attributes
    ----------
    index, time_ns : the frame's index and timestamp.
    image : ndarray (H, W, 3) uint8, BGR.
    person_mask : ndarray (H, W) uint8, ``1 + i`` where person ``i`` is seen, else 0.
    ids : tuple of int, one per person.
    joints_2d : ndarray (P, 15, 2), pixels, ``JOINTS`` order.
    visible : ndarray (P, 15) bool.
    joints_3d : ndarray (P, 15, 3), camera frame (OpenCV axes), metres.
    camera : Camera
    view : str, and ``azimuth_deg`` : float — the view of person 0.
    actions : tuple of str, one per person.
    """

    index: int
    time_ns: int
    image: np.ndarray
    person_mask: np.ndarray
    ids: tuple[int, ...]
    joints_2d: np.ndarray
    visible: np.ndarray
    joints_3d: np.ndarray
    camera: Camera
    view: str
    azimuth_deg: float
    actions: tuple[str, ...]


def projection_matrix(camera: Camera, near: float = NEAR, far: float = FAR) -> np.ndarray:
    """The OpenGL projection (4×4) under which TinyRenderer draws camera point X at pixel
    ``camera.project(X)`` (pixel centres at integers, rows growing downwards).

    In OpenGL's convention normalised x ∈ [−1, 1] spans ``u ∈ [−0.5, W − 0.5]``; TinyRenderer
    draws half a pixel right of and above that (measured with small spheres, and pinned by a
    test), so the principal point is moved by (−½, +½) before solving ``u = fx·X/Z + cx``.
    """
    w, h = camera.width, camera.height
    cx, cy = camera.cx - 0.5, camera.cy + 0.5
    return np.array([
        [2 * camera.fx / w, 0.0, 1.0 - (2 * cx + 1) / w, 0.0],
        [0.0, 2 * camera.fy / h, (2 * cy + 1) / h - 1.0, 0.0],
        [0.0, 0.0, -(far + near) / (far - near), -2 * far * near / (far - near)],
        [0.0, 0.0, -1.0, 0.0],
    ])


def view_matrix(camera: Camera) -> np.ndarray:
    """The OpenGL view (4×4) of a camera: OpenCV axes flipped to x right, y up, z backwards."""
    flip = np.diag([1.0, -1.0, -1.0])
    view = np.eye(4)
    view[:3, :3] = flip @ camera.rotation
    view[:3, 3] = flip @ camera.translation
    return view


def linear_depth(buffer: np.ndarray, near: float = NEAR, far: float = FAR) -> np.ndarray:
    """Camera-frame Z (metres) from OpenGL's non-linear depth buffer in [0, 1]."""
    return far * near / (far - (far - near) * buffer)


@lru_cache(maxsize=1)
def link_thickness() -> dict[str, float]:
    """Per humanoid link, the radius of its collision shape (boxes: half their least side), metres."""
    root = ET.fromstring(read_urdf_text(humanoid_urdf_path()))
    thickness = {}
    for link in root.iter("link"):
        geometry = link.find("collision/geometry")
        if geometry is None:
            continue
        shape = geometry[0]
        if shape.tag == "box":
            radius = min(float(v) for v in shape.get("size", "0 0 0").split()) / 2
        else:
            radius = float(shape.get("radius", 0.0))
        thickness[link.get("name")] = radius * 0.25
    return thickness


def joint_visibility(
    pixels: np.ndarray,
    depth_buffer: np.ndarray,
    segmentation: np.ndarray,
    body: int,
    link_index: dict[str, int],
) -> np.ndarray:
    """Which joints of one person are seen, from the depth buffer and segmentation.

    Parameters
    ----------
    pixels : ndarray (15, 3)
        Per joint ``u, v`` in pixels and ``Z`` (camera-frame depth, metres).
    depth_buffer : ndarray (H, W)
        OpenGL depth buffer in [0, 1] (see :func:`linear_depth`).
    segmentation : ndarray (H, W) int
        pybullet's object-and-link segmentation: ``uid + (link + 1) << 24``, −1 where empty.
    body : int
        The person's pybullet body id.
    link_index : dict
        Link name → pybullet link index.

    Returns
    -------
    ndarray (15,) bool
        A joint is visible when a pixel of the 3×3 block around it shows this person and one of
        the links meeting at the joint, and that surface is no nearer than the joint's depth
        minus the thickest of those links and 2 cm. (The block, not the one pixel, because the
        humanoid's shapes leave some joints — hips, shoulders — in millimetre gaps between parts.)
    """
    height, width = depth_buffer.shape
    meets, tolerance = _joint_links(tuple(sorted(link_index.items())))
    u = np.rint(pixels[:, 0]).astype(int)
    v = np.rint(pixels[:, 1]).astype(int)
    inside = (u >= 0) & (u < width) & (v >= 0) & (v < height) & (pixels[:, 2] > NEAR)
    step = np.array([-1, 0, 1])
    rows = np.clip(v[:, None, None] + step[None, :, None], 0, height - 1)
    cols = np.clip(u[:, None, None] + step[None, None, :], 0, width - 1)
    rows, cols = np.broadcast_arrays(rows, cols)
    seen = segmentation[rows, cols]
    links = np.clip(seen >> 24, 0, meets.shape[1] - 1)
    on_part = (seen >= 0) & ((seen & 0xFFFFFF) == body) & meets[
        np.arange(len(JOINTS))[:, None, None], links
    ]
    near_enough = linear_depth(depth_buffer[rows, cols]) >= (pixels[:, 2] - tolerance)[:, None, None]
    return inside & np.any(on_part & near_enough, axis=(1, 2))


@lru_cache(maxsize=4)
def _joint_links(link_index: tuple[tuple[str, int], ...]) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, a mask over ``1 + link index`` of the links meeting at it, and its depth
    tolerance (the thickest of those links plus 2 cm)."""
    index = dict(link_index)
    thickness = link_thickness()
    meets = np.zeros((len(JOINTS), max(index.values()) + 2), dtype=bool)
    tolerance = np.zeros(len(JOINTS))
    for k, name in enumerate(JOINTS):
        for link in JOINT_LINKS[name]:
            meets[k, index[link] + 1] = True
        tolerance[k] = max(thickness[link] for link in JOINT_LINKS[name]) + 0.02
    return meets, tolerance


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence the C++ warnings pybullet prints while parsing the humanoid's URDF."""
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def background(camera: Camera, texture: bool, seed: int) -> np.ndarray:
    """What the camera sees behind the people: a floor (the plane y = 0) below the horizon and a
    backdrop above it, BGR (H, W, 3) uint8.

    The floor is drawn here, by intersecting each pixel's ray with the plane, rather than as a
    pybullet body: TinyRenderer rasterises a large ground box several times slower than the
    people. ``texture`` adds a 0.5 m checkerboard to the floor and seeded blotches and stripes
    to the backdrop, so that features cannot rely on an empty background.
    """
    width, height = camera.width, camera.height
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    rays = camera.ray(np.stack([u.ravel(), v.ravel()], axis=1)) @ camera.rotation
    eye = -camera.rotation.T @ camera.translation
    down = rays[:, 1] < -1e-9
    reach = np.where(down, -eye[1] / np.where(down, rays[:, 1], -1.0), np.inf)
    floor = (reach < 0.8 * FAR).reshape(height, width)
    hits = (eye[None] + reach[:, None] * rays).reshape(height, width, 3)
    image = np.empty((height, width, 3), dtype=np.float64)
    image[:] = BACKDROP_BGR
    shade = np.asarray(FLOOR_RGB[::-1]) * 255.0
    if texture:
        rng = np.random.default_rng(seed)
        noise = rng.normal(0.0, 1.0, (max(height // 8, 2), max(width // 8, 2)))
        blotches = cv2.resize(noise, (width, height), interpolation=cv2.INTER_CUBIC)
        tint = np.array([0.8, 1.0, 1.2])
        image += 20.0 * blotches[..., None] * tint
        image += 12.0 * np.sign(np.sin(2 * np.pi * u / rng.uniform(20, 40)))[..., None]
        with np.errstate(invalid="ignore"):
            checker = (np.floor(hits[..., 0] / 0.5) + np.floor(hits[..., 2] / 0.5)) % 2
        floor_colour = shade[None, None] + np.where(checker == 1, 15.0, -15.0)[..., None]
    else:
        floor_colour = np.broadcast_to(shade, image.shape)
    image[floor] = floor_colour[floor]
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


class Scene:
    """A pybullet DIRECT client holding the people and the distractor ball."""

    def __init__(self, people: int, distractor: bool) -> None:
        self.client = BulletClient(connection_mode=p.DIRECT)
        with _quiet_stdout():
            self.bodies = [
                self.client.loadURDF(str(humanoid_urdf_path()), globalScaling=0.25)
                for _ in range(people)
            ]
        self.link_index = {
            self.client.getJointInfo(self.bodies[0], j)[12].decode(): j
            for j in range(self.client.getNumJoints(self.bodies[0]))
        }
        self.joint_index = {
            self.client.getJointInfo(self.bodies[0], j)[1].decode(): j
            for j in range(self.client.getNumJoints(self.bodies[0]))
        }
        for person, body in enumerate(self.bodies):
            outfit = OUTFITS[person % len(OUTFITS)]
            for link, garment in LINK_GARMENT.items():
                rgb = SKIN if garment == "skin" else outfit[garment]
                self.client.changeVisualShape(body, self.link_index[link], rgbaColor=[*rgb, 1.0])
        self.ball = None
        if distractor:
            ball_shape = self.client.createVisualShape(
                p.GEOM_SPHERE, radius=DISTRACTOR_RADIUS, rgbaColor=[*SKIN, 1.0]
            )
            self.ball = self.client.createMultiBody(baseMass=0, baseVisualShapeIndex=ball_shape)

    def pose(self, person: int, root: np.ndarray, rotations: np.ndarray) -> None:
        """Put a person in one frame's pose (root position, skeleton rotations)."""
        body = self.bodies[person]
        q = rotations[0]
        self.client.resetBasePositionAndOrientation(body, root.tolist(), [q[1], q[2], q[3], q[0]])
        for joint, state in pybullet_joint_states(rotations).items():
            self.client.resetJointStateMultiDof(body, self.joint_index[joint], state)

    def place_ball(self, position: np.ndarray) -> None:
        if self.ball is not None:
            self.client.resetBasePositionAndOrientation(self.ball, position.tolist(), [0, 0, 0, 1])

    def draw(self, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8, OpenGL depth buffer (H, W) and segmentation (H, W) of a camera."""
        _, _, rgba, depth, segmentation = self.client.getCameraImage(
            camera.width,
            camera.height,
            viewMatrix=view_matrix(camera).T.ravel().tolist(),
            projectionMatrix=projection_matrix(camera).T.ravel().tolist(),
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            lightDirection=[0.4, 1.0, 0.6],
            lightAmbientCoeff=0.55,
            lightDiffuseCoeff=0.5,
            lightSpecularCoeff=0.05,
            shadow=0,
        )
        shape = (camera.height, camera.width)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(*shape, 4)[..., :3]
        depth = np.asarray(depth, dtype=np.float32).reshape(shape)
        return rgb, depth, np.asarray(segmentation, dtype=np.int32).reshape(shape)

    def close(self) -> None:
        self.client.disconnect()


def _ball_path(pelvis: np.ndarray, right: np.ndarray, toward: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per frame, a point on a Lissajous loop beside and in front of the pelvis, about hand height."""
    phase = 2 * np.pi * t / 2.5
    return (
        pelvis
        + right[None] * (0.55 + 0.25 * np.sin(phase))[:, None]
        + toward[None] * 0.35
        + np.array([0.0, 1.0, 0.0])[None] * (0.1 + 0.25 * np.sin(2 * phase))[:, None]
    )


def render_clip(
    motion: Motion | str,
    *,
    view: str | float = "front",
    size: tuple[int, int] = (320, 240),
    frames: int | None = None,
    elevation: float = 8.0,
    distance: float = 3.5,
    fov: float = 45.0,
    fps: float | None = None,
    follow: bool = False,
    noise: float = 0.0,
    texture: bool = False,
    distractor: bool = False,
    second_person: Motion | str | None = None,
    seed: int = 0,
    framing: Framing = "full",
) -> Iterator[RenderedFrame]:
    """Render a clip from one camera, frame by frame, with its truth.

    Parameters
    ----------
    motion : Motion or str
        The clip, or a name or path for :func:`plugins.mocap.load_clip`.
    view : str or float
        ``front``, ``left``, ``right`` or an azimuth in degrees (see :mod:`.placement`).
    size : (W, H)
    frames : int, optional
        How many frames (default: the clip's length); a longer request loops a looping clip
        and holds the last frame of another (:meth:`Motion.extended`).
    elevation, distance, fov : camera elevation (degrees), least distance to the target
        (metres; the camera backs off until the people fit) and vertical field of view (degrees).
    fps : float, optional
        Resample the clip to this frame rate first.
    follow : bool
        ``False`` (default): a still camera framing the whole trajectory, as paper 000's still
        camera; ``True``: the camera translates with the person's root.
    noise : float
        Standard deviation of Gaussian pixel noise, grey levels.
    texture : bool
        A textured backdrop instead of a plain one.
    distractor : bool
        A skin-coloured ball moving beside the person.
    second_person : Motion or str, optional
        A second person (id 1) beside the first, to its right on the image, starting half-way
        through its clip.
    seed : int
        Seeds the backdrop texture and the noise.
    framing : {"full", "upper"}
        What the camera keeps in the picture: every joint (default), or only the upper body's
        (:data:`UPPER_BODY_JOINTS`); the camera then starts at most :data:`UPPER_BODY_DISTANCE`
        away, so that the arms fill the image as in paper 000's upper-body shots, and the legs may
        leave the picture. The truth is
        exact either way (joints outside the image are projected all the same).

    Yields
    ------
    RenderedFrame
    """
    first = load_clip(motion) if isinstance(motion, str) else motion
    if fps is not None:
        first = first.resample(fps)
    count = frames or len(first)
    people = [first.extended(count)]
    azimuth = view_azimuth(view)
    heading = mean_heading(people[0].heading())
    toward = camera_direction(heading, azimuth)
    right_on_image = np.cross(np.array([0.0, 1.0, 0.0]), toward)
    if second_person is not None:
        other = load_clip(second_person) if isinstance(second_person, str) else second_person
        other = other.resample(first.fps) if abs(other.fps - first.fps) > 1e-6 else other
        other = other.extended(count + len(other) // 2).slice(len(other) // 2)
        shift = (people[0].root_position.mean(axis=0) - other.root_position.mean(axis=0)) * [1, 0, 1]
        shift = shift + 0.9 * right_on_image - 0.4 * toward
        people.append(replace(other, root_position=other.root_position + shift))
    joints_world = np.stack([person.joint_positions() for person in people], axis=1)
    framed = joints_world if framing == "full" else joints_world[:, :, list(UPPER_BODY_INDICES)]
    cameras, _ = frame_cameras(
        framed.reshape(count, -1, 3),
        toward,
        size=size,
        fov_deg=fov,
        elevation_deg=elevation,
        # The camera only ever backs away from its start until the points fit, so a close-up
        # must start close.
        distance=distance if framing == "full" else min(distance, UPPER_BODY_DISTANCE),
        follow=people[0].root_position if follow else None,
    )
    times = np.arange(count) * first.frame_time
    ball = _ball_path(joints_world[:, 0, JOINTS.index("pelvis")], right_on_image, toward, times)
    backdrops: dict[bytes, np.ndarray] = {}
    rng = np.random.default_rng(seed)
    label = view_label(azimuth)
    scene = Scene(len(people), distractor)
    try:
        for t in range(count):
            for i, person in enumerate(people):
                scene.pose(i, person.root_position[t], person.rotations[t])
            scene.place_ball(ball[t])
            camera = cameras[t]
            rgb, depth_buffer, segmentation = scene.draw(camera)
            # Pixels of body ``uid``, link ``l`` hold ``uid + (l + 1) << 24``; empty ones −1.
            seen_body = segmentation & 0xFFFFFF
            person_mask = np.zeros(segmentation.shape, dtype=np.uint8)
            for i, uid in enumerate(scene.bodies):
                person_mask[seen_body == uid] = i + 1
            key = camera.translation.tobytes() + camera.rotation.tobytes()
            if key not in backdrops:
                backdrops = {key: background(camera, texture, seed)}
            image = backdrops[key].copy()
            cv2.copyTo(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), (segmentation >= 0).view(np.uint8), image)
            if noise > 0:
                noisy = image + rng.normal(0.0, noise, image.shape)
                image = np.clip(np.rint(noisy), 0, 255)
            joints_3d = np.stack([camera.to_camera(joints_world[t, i]) for i in range(len(people))])
            joints_2d = np.stack([camera.project(j) for j in joints_3d])
            visible = np.stack([
                joint_visibility(
                    np.concatenate([joints_2d[i], joints_3d[i, :, 2:]], axis=1),
                    depth_buffer, segmentation, scene.bodies[i], scene.link_index,
                )
                for i in range(len(people))
            ])
            yield RenderedFrame(
                index=t,
                time_ns=int(round(times[t] * 1e9)),
                image=np.ascontiguousarray(image, dtype=np.uint8),
                person_mask=person_mask,
                ids=tuple(range(len(people))),
                joints_2d=joints_2d,
                visible=visible,
                joints_3d=joints_3d,
                camera=camera,
                view=label,
                azimuth_deg=azimuth,
                actions=tuple(person.action for person in people),
            )
    finally:
        scene.close()
