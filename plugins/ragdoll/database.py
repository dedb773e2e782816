"""The motion-capture pose database: descriptors of every capture frame, a k-d tree, action labels.

Paper 001, Sec. 2: the captures are "recalculated to meet the same angle representation used for
our ragdolls"; every pose carries its sequence's action label; the nearest neighbour of the
ragdoll's descriptor is the prediction, and its label is the frame's action. The prediction is the
*successor* of the matched capture frame (the pose one frame later), since it steers the next frame.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from plugins.ragdoll.body import stature
from plugins.ragdoll.descriptor import (
    DESCRIPTOR_VERSION,
    canonical_pose,
    hip_centre,
    mirror_canonical,
    pose_descriptor,
    temporal_descriptor,
    travel_speed,
)


@dataclass(frozen=True)
class Clip:
    """One capture: joints (T, 15, 3) world y-up metres in JOINTS order, its frame time and action."""

    name: str
    joints: np.ndarray
    frame_time: float
    action: str


@dataclass(frozen=True)
class DatabaseConfig:
    """What a database depends on besides its clips (part of the cache key)."""

    fps: float = 30.0
    history: int = 1
    temporal: str = "stack"
    temporal_weight: float = 1.0
    mirror: bool = True
    speed_weight: float = 2.0
    """Descriptor units per stature/s of hip travel (:func:`travel_speed`); 0 matches poses only."""
    speed_window: float = 0.4
    """Seconds of trailing history the travel speed spans."""

    @property
    def speed_frames(self) -> int:
        """``speed_window`` in frames at ``fps``."""
        return max(int(round(self.speed_window * self.fps)), 1)


def resample_joints(joints: np.ndarray, frame_time: float, fps: float) -> np.ndarray:
    """Joints (T, 15, 3) sampled every ``frame_time`` s, linearly re-sampled at ``fps``."""
    j = np.asarray(joints, dtype=np.float64)
    duration = (len(j) - 1) * frame_time
    count = max(int(np.floor(duration * fps + 1e-9)) + 1, 1)
    source = np.minimum(np.arange(count) / fps / frame_time, len(j) - 1)
    lower = np.floor(source).astype(int)
    upper = np.minimum(lower + 1, len(j) - 1)
    fraction = (source - lower)[:, None, None]
    return (1.0 - fraction) * j[lower] + fraction * j[upper]


_SCAN_QUERIES = 64
"""Most queries :meth:`MotionDatabase.query` answers with a :class:`NearestScan` at once."""


class NearestScan:
    """The nearest row of a :class:`cKDTree` for each of a few queries, by one matrix product.

    In the descriptor's 39–40 dimensions the tree visits most of its leaves for a ragdoll's pose,
    which is rarely near any capture; ``|x − q|² − |q|² = |x|² − 2 x·q`` for every row and query
    at once costs a fraction of that. Identical rows are scanned once, answered as the tree
    answers them (by its first in the tree's order); rows within the expanded form's rounding of
    the nearest are settled by their distances computed directly, the first in the tree's order
    among equals. Its memory grows with queries × rows: it is meant for the few queries of a frame.
    """

    def __init__(self, tree: cKDTree) -> None:
        self._data = tree.data
        rows = tree.data[tree.indices]
        _, first = np.unique(rows, axis=0, return_index=True)
        first.sort()
        self._answer = tree.indices[first]
        """Per scanned row, the index into the tree's data the tree answers for it."""
        unique = rows[first]
        # (D + 1, N): −2 xᵀ over |x|², so that [q, 1] @ it is the expanded form in one product.
        self._expanded = np.vstack([-2.0 * unique.T, (unique * unique).sum(axis=1)])
        # Scratch for points apart only in their last coordinate (:meth:`_expanded_form`): the
        # shared part of their product, filled per query, over the last coordinate's row.
        self._shared_and_last = np.stack([np.zeros(len(unique)), self._expanded[-2]])
        self._largest = float(self._expanded[-1].max(initial=0.0))

    def nearest(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices into the tree's data (M,) and distances (M,) of the rows nearest ``queries`` (M, D)."""
        q = np.asarray(queries, dtype=np.float64)
        expanded = self._expanded_form(q)
        rank = expanded.argmin(axis=1)
        # Far above the expanded form's rounding (a few ulps of |x|² + |q|² per term).
        rounding = 1e-9 * (self._largest + (q * q).sum(axis=1))
        near = expanded <= (expanded[np.arange(len(q)), rank] + rounding)[:, None]
        if np.count_nonzero(near) > len(q):
            return self._closest(q, *np.nonzero(near))
        index = self._answer[rank]
        offsets = self._data[index] - q
        return index, np.sqrt((offsets * offsets).sum(axis=1))

    def _expanded_form(self, q: np.ndarray) -> np.ndarray:
        if len(q) > 1 and (q[1:, :-1] == q[0, :-1]).all():
            # Points apart only in their last coordinate (the ragdoll's pose at several speeds):
            # the rest's part of the product is one row's, the last's a multiple of its row.
            np.matmul(np.append(q[0, :-1], (0.0, 1.0)), self._expanded, out=self._shared_and_last[0])
            coefficients = np.ones((len(q), 2))
            coefficients[:, 1] = q[:, -1]
            return coefficients @ self._shared_and_last
        return np.column_stack([q, np.ones(len(q))]) @ self._expanded

    def _closest(self, q: np.ndarray, query: np.ndarray, rank: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Of the candidate (query, rank) pairs, each query's nearest; the first scanned of equals."""
        index = self._answer[rank]
        offsets = self._data[index] - q[query]
        distances = np.sqrt((offsets * offsets).sum(axis=1))
        ranked = np.lexsort((rank, distances, query))
        first = ranked[np.flatnonzero(np.diff(query[ranked], prepend=-1))]
        return index[first], distances[first]


@dataclass(frozen=True)
class Match:
    """A database answer: the voted label and its vote share, and the matched entry."""

    label: str
    score: float
    index: int
    distance: float


class MotionDatabase:
    """Descriptors of every frame of every clip (and their mirror images), in a cKDTree.

    Attributes
    ----------
    descriptors : (N, D) array
    labels : (N,) array of str, each entry's clip action
    clip_of : (N,) int array, index into ``clip_names``
    frame_of : (N,) int array, frame within its clip (at ``config.fps``)
    next_poses : (N, 15, 3) array, canonical pose (:func:`canonical_pose`) one frame later
    speeds : (N,) array, the hips' :func:`travel_speed` at each entry (statures/s)
    """

    def __init__(
        self,
        descriptors: np.ndarray,
        labels: np.ndarray,
        clip_of: np.ndarray,
        frame_of: np.ndarray,
        next_poses: np.ndarray,
        clip_names: list[str],
        config: DatabaseConfig,
        speeds: np.ndarray | None = None,
    ) -> None:
        self.descriptors = descriptors
        self.labels = labels
        self.clip_of = clip_of
        self.frame_of = frame_of
        self.next_poses = next_poses
        self.clip_names = clip_names
        self.config = config
        self.speeds = np.zeros(len(labels)) if speeds is None else np.asarray(speeds, dtype=np.float64)
        self._label_names: list[str] = labels.tolist()
        self.tree = cKDTree(descriptors)
        # Poses and travel in one space: a query that knows how fast the person moves (the ragdoll's
        # does) is matched on both, one that does not (a single pose) on the pose alone.
        self.motion_tree = cKDTree(np.column_stack([descriptors, config.speed_weight * self.speeds]))
        self._pose_scan, self._motion_scan = NearestScan(self.tree), NearestScan(self.motion_tree)

    @property
    def actions(self) -> list[str]:
        """The label set: the actions of the database's clips."""
        return sorted(set(self.labels.tolist()))

    def __len__(self) -> int:
        return len(self.labels)

    @classmethod
    def build(cls, clips: Iterable[Clip], config: DatabaseConfig = DatabaseConfig()) -> MotionDatabase:
        """Compute the descriptors of all frames of ``clips`` at ``config.fps``."""
        descriptors, labels, clip_of, frame_of, next_poses, names, speeds = [], [], [], [], [], [], []
        for c, clip in enumerate(clips):
            names.append(clip.name)
            joints = resample_joints(clip.joints, clip.frame_time, config.fps)
            speed = travel_speed(hip_centre(joints), stature(joints), config.fps, config.speed_frames)
            canonical = canonical_pose(joints)
            variants = [canonical, mirror_canonical(canonical)] if config.mirror else [canonical]
            for pose in variants:
                single = pose_descriptor(pose)
                descriptors.append(
                    temporal_descriptor(single, config.history, config.temporal, config.temporal_weight)
                )
                successor = np.minimum(np.arange(len(pose)) + 1, len(pose) - 1)
                next_poses.append(pose[successor])
                labels.extend([clip.action] * len(pose))
                speeds.append(speed)
                clip_of.append(np.full(len(pose), c))
                frame_of.append(np.arange(len(pose)))
        if not descriptors:
            raise ValueError("a motion database needs at least one clip")
        return cls(
            np.concatenate(descriptors), np.array(labels), np.concatenate(clip_of),
            np.concatenate(frame_of), np.concatenate(next_poses), names, config, np.concatenate(speeds),
        )

    @classmethod
    def cached(
        cls, clips: list[Clip], config: DatabaseConfig = DatabaseConfig(), cache_dir: str | None = None
    ) -> MotionDatabase:
        """:meth:`build`, or load it from ``cache_dir`` when the clips and config are unchanged.

        The key hashes every clip's joints, frame time and action, the config and
        :data:`DESCRIPTOR_VERSION`; the default directory is ``~/.cache/motion-workbench/ragdoll``
        (``$XDG_CACHE_HOME`` honoured).
        """
        path = Path(cache_dir or _default_cache_dir()) / f"motion-db-{database_key(clips, config)}.npz"
        if path.is_file():
            try:
                return cls.load(path, config)
            except (OSError, ValueError, KeyError):
                path.unlink(missing_ok=True)
        db = cls.build(clips, config)
        db.save(path)
        return db

    def save(self, path: str | os.PathLike[str]) -> None:
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(target.name + f".{os.getpid()}.tmp.npz")
        np.savez(
            partial, descriptors=self.descriptors, labels=self.labels, clip_of=self.clip_of,
            frame_of=self.frame_of, next_poses=self.next_poses, clip_names=np.array(self.clip_names),
            speeds=self.speeds,
        )
        # Atomic, so two runs building the same database at once never read a half-written file.
        os.replace(partial, target)

    @classmethod
    def load(cls, path: str | os.PathLike[str], config: DatabaseConfig) -> MotionDatabase:
        with np.load(path, allow_pickle=False) as data:
            return cls(
                data["descriptors"], data["labels"], data["clip_of"], data["frame_of"],
                data["next_poses"], data["clip_names"].tolist(), config, data["speeds"],
            )

    def query(self, descriptors: np.ndarray, k: int = 1, speeds: np.ndarray | None = None) -> list[Match]:
        """The prediction for each descriptor (M, D): majority label of its ``k`` nearest.

        ``k=1`` is the paper's nearest neighbour. Ties go to the nearer neighbour's label. With
        ``speeds`` (M,), the travel speeds (statures/s) of the queries, entries are matched on
        pose and speed (:attr:`DatabaseConfig.speed_weight`); without, on the pose alone.
        """
        q = np.atleast_2d(np.asarray(descriptors, dtype=np.float64))
        kk = max(1, min(k, len(self)))
        tree, scan = self.tree, self._pose_scan
        if speeds is not None:
            speed = np.asarray(speeds, dtype=np.float64).reshape(len(q), 1)
            q = np.concatenate([q, self.config.speed_weight * speed], axis=1)
            tree, scan = self.motion_tree, self._motion_scan
        if kk == 1:
            # A frame's few queries by the scan, bulk ones by the tree: the same answers.
            if len(q) <= _SCAN_QUERIES:
                indices, distances = scan.nearest(q)
            else:
                distances, indices = tree.query(q, k=1)
            return [
                Match(self._label_names[i], 1.0, i, d) for i, d in zip(indices.tolist(), distances.tolist(), strict=True)
            ]
        distances, indices = tree.query(q, k=kk)
        distances = distances.reshape(len(q), kk)
        indices = indices.reshape(len(q), kk)
        matches = []
        for dist, idx in zip(distances, indices, strict=True):
            votes = self.labels[idx]
            values, first, counts = np.unique(votes, return_index=True, return_counts=True)
            # Most votes wins; among equals, the label whose first vote is nearest.
            best = np.lexsort((first, -counts))[0]
            matches.append(Match(str(values[best]), float(counts[best] / kk), int(idx[0]), float(dist[0])))
        return matches


def database_key(clips: list[Clip], config: DatabaseConfig) -> str:
    """A content hash of the clips, the config and the descriptor version (16 hex digits)."""
    h = hashlib.sha256()
    h.update(f"v{DESCRIPTOR_VERSION}|{config!r}".encode())
    for clip in clips:
        h.update(f"|{clip.name}|{clip.action}|{clip.frame_time!r}|".encode())
        h.update(np.ascontiguousarray(clip.joints, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def _default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "motion-workbench" / "ragdoll"


def library_clips(names: Iterable[str] | None = None, actions: Iterable[str] | None = None) -> list[Clip]:
    """Clips from the motion-capture library (:mod:`plugins.mocap`), optionally restricted.

    Parameters
    ----------
    names : clip names or motion-file paths; default every clip of ``clip_names()``.
    actions : keep only clips with these action labels (e.g. the paper's stand, walk, run).
    """
    from plugins.mocap import clip_names, load_clip

    wanted = set(actions) if actions is not None else None
    clips = []
    for name in list(names) if names is not None else clip_names():
        motion = load_clip(name)
        if wanted is not None and motion.action not in wanted:
            continue
        clips.append(Clip(str(name), motion.joint_positions(), float(motion.frame_time), motion.action))
    if not clips:
        raise ValueError(f"no motion-capture clip has an action in {sorted(wanted or [])}")
    return clips

