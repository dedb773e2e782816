"""Ragdoll speed: ms per person per frame for each backend, and motion-database build/query times.

Prints one JSON object: wall and CPU ms (best of ``--repeats``; on a shared machine the CPU time
is the figure, one core: ``taskset -c 0``). Run: ``.venv/bin/python benchmarks/ragdoll.py [--frames N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np

from plugins.messages import JOINTS
from plugins.ragdoll.backend import facing_camera
from plugins.ragdoll.body import BODY_INDEX
from plugins.ragdoll.bullet import PybulletRagdoll
from plugins.ragdoll.controller import ControlSettings, PersonRagdoll
from plugins.ragdoll.database import DatabaseConfig, MotionDatabase, library_clips
from plugins.ragdoll.descriptor import pose_descriptor
from plugins.ragdoll.planar import PymunkRagdoll

UP = np.array([0.0, -1.0, 0.0])
HINTS = list(JOINTS) + ["torso", "hand_l", "hand_r", "foot_l", "foot_r"]


def _walk_rays(clip: np.ndarray) -> list[np.ndarray]:
    """Rays to a walking capture placed 5 m in front of an upright camera."""
    out = []
    for joints in clip:
        cam = joints * np.array([1.0, -1.0, -1.0]) + np.array([0.0, 1.0, 5.0])
        ends = cam[[JOINTS.index(n) for n in ("pelvis", "wrist_l", "wrist_r", "ankle_l", "ankle_r")]]
        points = np.vstack([cam, ends])
        out.append(points / np.linalg.norm(points, axis=1, keepdims=True))
    return out


def _per_frame_ms(person: PersonRagdoll, rays: list[np.ndarray], frames: int) -> tuple[float, float]:
    """Wall and CPU (this process) ms per frame: on a shared machine the CPU time is the figure."""
    reliability = np.ones(len(HINTS))
    for r in rays[:5]:
        person.step(r, HINTS, reliability)
    start, cpu = time.perf_counter(), time.process_time()
    for f in range(frames):
        person.step(rays[f % len(rays)], HINTS, reliability)
    return (time.perf_counter() - start) / frames * 1e3, (time.process_time() - cpu) / frames * 1e3


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--steps", type=int, default=ControlSettings().steps, help="sub-steps per frame")
    parser.add_argument("--repeats", type=int, default=3, help="fresh ragdolls per backend; the best counts")
    args = parser.parse_args()
    result: dict[str, object] = {}

    start = time.perf_counter()
    clips = library_clips()
    result["library_load_s"] = time.perf_counter() - start
    start = time.perf_counter()
    db = MotionDatabase.build(clips, DatabaseConfig())
    result["database_build_s"] = time.perf_counter() - start
    result["database_poses"] = len(db)
    with tempfile.TemporaryDirectory() as cache:
        MotionDatabase.cached(clips, DatabaseConfig(), cache)
        start = time.perf_counter()
        MotionDatabase.cached(clips, DatabaseConfig(), cache)
        result["database_cached_load_s"] = time.perf_counter() - start
    queries = pose_descriptor(np.concatenate([c.joints for c in clips]))
    start = time.perf_counter()
    for q in queries[:500]:
        db.query(q)
    result["database_query_ms"] = (time.perf_counter() - start) / 500 * 1e3

    walk = next(c for c in clips if c.name == "walk").joints
    rays = _walk_rays(walk)
    settings = ControlSettings(steps=args.steps)
    # As the nodes do: a frame's sub-steps span the frame, whatever their number.
    timestep = 1.0 / (settings.fps * settings.steps)
    pelvis = walk[0, JOINTS.index("pelvis")] * np.array([1.0, -1.0, -1.0]) + np.array([0.0, 1.0, 5.0])
    backends = {
        "pybullet": lambda: PybulletRagdoll(1.75, facing_camera(pelvis, UP), timestep=timestep),
        "pymunk": lambda: PymunkRagdoll(1.75, pelvis, timestep=timestep),
    }
    for name, make in backends.items():
        # Best of --repeats fresh ragdolls: other jobs' load only ever adds time.
        runs = []
        for _ in range(args.repeats):
            ragdoll = make()
            runs.append(_per_frame_ms(PersonRagdoll(ragdoll, UP, settings, db), rays, args.frames))
            ragdoll.close()
        result[f"{name}_ms_per_person_frame"] = min(wall for wall, _ in runs)
        result[f"{name}_cpu_ms_per_person_frame"] = min(cpu for _, cpu in runs)
    result["steps_per_frame"] = settings.steps
    result["targets_ms"] = {"pybullet": 5.0, "pymunk": 1.0}
    result["load_average_1min"] = os.getloadavg()[0]
    result["bodies"] = len(BODY_INDEX)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
