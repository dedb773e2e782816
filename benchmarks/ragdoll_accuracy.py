"""Paper 001's accuracy tables: per-frame action accuracy of the ragdoll on rendered clips.

Runs, in process, the nodes of ``pipelines/ragdoll_action{,_pymunk}.yaml`` — ``dataset.truth`` →
``hints.simulated`` (seeded) → ``ragdoll.{pybullet,pymunk}`` → ``action.hmm`` — over rendered
walk and run clips from three views, and prints one JSON object: per backend × clip × view × seed
the raw (``/ragdoll/action``) and filtered (``/labels/action``, causal) accuracy, the accuracy
``action.hmm_window`` and ``action.vote`` give in its place (``smoothed``, ``voted``: centred
windows, so a label may wait for the frames after it; ``pipelines/ab_action_filters.yaml`` runs
the three), and the predicted-label counts (one confusion row: a clip's truth label never changes). ``--sweep noise`` instead varies
the detector's position noise and drop-out. Clips are rendered into ``--data`` when missing.

Run: ``.venv/bin/python benchmarks/ragdoll_accuracy.py [--sweep views|noise] [--seeds 0 1 2]``.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PARTS = ["head", "torso", "hand_l", "hand_r", "foot_l", "foot_r", "shoulder_l", "shoulder_r",
         "elbow_l", "elbow_r", "knee_l", "knee_r"]
"""The pipelines' ``hints.parts``."""
ACTIONS = ["stand", "walk", "run"]


def render(data: Path, clip: str, view: str, frames: int) -> Path:
    """The rendered clip folder, rendered through the CLI when it is not there yet."""
    out = data / f"{clip}-{view}-{frames}"
    if not (out / "truth.mcap").is_file():
        subprocess.run(
            [sys.executable, "-m", "workbench.cli", "dataset", "render", "--clip", clip, "--view", view,
             "--frames", str(frames), "--size", "320x240", "--out", str(out)],
            check=True, cwd=ROOT, capture_output=True,
        )
    return out


def _load(path: Path) -> list[dict]:
    from plugins.messages import Action, Camera, Pose2D
    from workbench.recording import Recording, default_types

    types = {**default_types(), Pose2D.type_name: Pose2D, Camera.type_name: Camera, Action.type_name: Action}
    frames: dict[int, dict] = collections.defaultdict(dict)
    with Recording(path / "truth.mcap", types) as recording:
        for topic, _, message in recording.messages(["/truth/pose2d", "/truth/camera", "/truth/action"]):
            frames[message.frame][topic.rsplit("/", 1)[-1]] = message
    return [frames[k] for k in sorted(frames)]


def run_one(job: dict) -> dict:
    """One clip through the nodes: accuracies, predicted-label counts and ms per frame."""
    from plugins.action.hmm import ActionHMM, ActionHMMWindow
    from plugins.action.vote import ActionVote
    from plugins.hints.simulated import SimulatedHints
    from plugins.ragdoll.nodes import PybulletRagdollNode, PymunkRagdollNode
    from workbench import Context

    data = _load(Path(job["path"]))
    hints = SimulatedHints(
        SimulatedHints.Params(seed=job["seed"], parts=PARTS, noise=job.get("noise", {})), Context(node_id="hints")
    )
    node_class = PybulletRagdollNode if job["backend"] == "pybullet" else PymunkRagdollNode
    ragdoll = node_class(node_class.Params(actions=ACTIONS, **job.get("ragdoll", {})), Context(node_id="ragdoll"))
    hmm = ActionHMM(ActionHMM.Params(**job.get("hmm", {})), Context(node_id="labels"))
    windowed = {
        "smoothed": ActionHMMWindow(ActionHMMWindow.Params(**job.get("hmm", {})), Context(node_id="smoothed")),
        "voted": ActionVote(ActionVote.Params(), Context(node_id="voted")),
    }
    raw, filtered, truth, actions = [], [], [], []
    spent = 0.0
    for f, message in enumerate(data):
        h = hints.process(f, message["pose2d"])["hints"]
        start = time.perf_counter()
        out = ragdoll.process(f, hints=h, camera=message["camera"])
        spent += time.perf_counter() - start
        out["action"].frame = f
        actions.append(out["action"])
        predicted = {p.id: p.label for p in out["action"].people}
        causal = {p.id: p.label for p in hmm.process(f, out["action"])["action"].people}
        # Scored per truth person, as `workbench compare` does: a frame left unlabelled is wrong.
        for person in message["action"].people:
            raw.append(predicted.get(person.id))
            filtered.append(causal.get(person.id))
            truth.append(person.label)
    ragdoll.close()
    # The windowed filters as the executor runs them: each frame's window of labels about it.
    labelled = {"raw": raw, "filtered": filtered}
    for key, node in windowed.items():
        before, after = node.window().before, node.window().after
        labelled[key] = []
        for f, message in enumerate(data):
            decoded = {p.id: p.label for p in node.process(f, actions[max(0, f - before):f + after + 1])["action"].people}
            labelled[key] += [decoded.get(person.id) for person in message["action"].people]
    truth_a = np.array(truth, dtype=object)
    counts = collections.Counter(label for label in raw if label is not None)
    return {
        **{k: v for k, v in job.items() if k != "path"},
        **{key: float(np.mean(np.array(labels, dtype=object) == truth_a)) if len(truth) else 0.0
           for key, labels in labelled.items()},
        "predicted": [counts.get(a, 0) for a in ACTIONS],
        "unlabelled": raw.count(None),
        "ms_per_frame": spent / max(len(data), 1) * 1e3,
    }


def summarise(results: list[dict], keys: tuple[str, ...]) -> list[dict]:
    """Mean / min / max over seeds per group, and the summed confusion row."""
    groups: dict[tuple, list[dict]] = collections.defaultdict(list)
    for r in results:
        groups[tuple(json.dumps(r.get(k), sort_keys=True) for k in keys)].append(r)
    out = []
    for _, rows in groups.items():
        row = {k: rows[0].get(k) for k in keys}
        for metric in ("raw", "filtered", "smoothed", "voted"):
            values = [r[metric] for r in rows]
            row[metric] = {"mean": float(np.mean(values)), "min": min(values), "max": max(values)}
        row["predicted"] = dict(zip(ACTIONS, np.sum([r["predicted"] for r in rows], axis=0).tolist(), strict=True))
        row["unlabelled"] = int(sum(r["unlabelled"] for r in rows))
        row["ms_per_frame"] = float(np.mean([r["ms_per_frame"] for r in rows]))
        out.append(row)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sweep", choices=["views", "noise"], default="views")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--backends", nargs="+", default=["pybullet", "pymunk"])
    parser.add_argument("--clips", nargs="+", default=["walk", "run"])
    parser.add_argument("--views", nargs="+", default=["front", "left", "right"])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--data", type=Path, default=Path(os.environ.get("TMPDIR", "/tmp")) / "ragdoll-accuracy")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ragdoll", type=json.loads, default={}, help='ragdoll params as JSON, e.g. \'{"neighbours": 5}\'')
    parser.add_argument("--hmm", type=json.loads, default={}, help='action.hmm params as JSON, e.g. \'{"stay": 0.95}\'')
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    jobs = []
    if args.sweep == "views":
        for backend in args.backends:
            for clip in args.clips:
                for view in args.views:
                    path = render(args.data, clip, view, args.frames)
                    jobs += [
                        dict(backend=backend, clip=clip, view=view, seed=s, ragdoll=args.ragdoll, hmm=args.hmm, path=str(path))
                        for s in args.seeds
                    ]
        keys: tuple[str, ...] = ("backend", "clip", "view")
    else:
        settings = [{"position_sigma": v} for v in (0.0, 0.05, 0.1, 0.2, 0.3)]
        settings += [{"drop_prob": v} for v in (0.0, 0.3, 0.5, 0.7)]
        for backend in args.backends:
            for clip in args.clips:
                for view in args.views:
                    path = render(args.data, clip, view, args.frames)
                    jobs += [
                        dict(
                            backend=backend, clip=clip, view=view, seed=s, noise=n, ragdoll=args.ragdoll, hmm=args.hmm,
                            path=str(path),
                        )
                        for n in settings for s in args.seeds
                    ]
        keys = ("backend", "clip", "view", "noise")
    load = os.getloadavg()[0]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(run_one, jobs))
    print(json.dumps({"load_average_1min": load, "seeds": args.seeds, "frames": args.frames, "ragdoll": args.ragdoll,
                      "hmm": args.hmm, "summary": summarise(results, keys), "runs": results}, indent=1))


if __name__ == "__main__":
    main()
