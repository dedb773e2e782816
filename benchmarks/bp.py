"""Belief propagation speed and convergence, against pgmpy, in one run; prints JSON.

- ``window``: loopy BP on paper 000's multi-frame window (7 frames × 4 arm joints = 28 nodes,
  9…88 candidates per node), sequential and flooding schedules: time per run, iterations to a
  largest message change below 1e-4 over random windows, and how many nodes' most believed state
  ten iterations already give.
- ``views_together``: one window under three views' tables (same graph and state sets; the views
  differ in evidence and limb tables, not in Eq. 12's temporal links), three separate sequential
  runs against one ``belief_propagation_many`` run, from log tables; and ``as_model_ms``: the
  batched run as ``plugins.inference.model`` makes it, the tables given as ``float32``
  ``ScaledTable`` s, the temporal ones shared by the views (made untimed: the model caches them
  per frame), with the largest belief difference from the separate runs.
- ``single_frame``: the tree-shaped single-frame model (two elbow–wrist chains), our exact tree
  schedule against pgmpy's exact ``BeliefPropagation`` on the same factors: time, ratio,
  agreement; with detected-size and uniform-grid-size state sets, and the detected frame with the
  model's wrist_l–wrist_r edge (one chain of four, ``single_frame_wrists_edge``). Model building
  is untimed for pgmpy: its model (its factors given as probabilities) and junction tree, rebuilt
  untimed before every repeat so that each timed ``query`` calibrates from scratch. Ours is timed
  from a built network, given its tables as probabilities too (``scaled_pairwise``, like pgmpy's
  factors: ``speedup``) or as log tables only (``speedup_log_tables``: our run exponentiates
  them, pgmpy's does not), and — since our network lays out its stacked tables when it is built,
  and the arm model builds one per frame and view — with the network's construction from the log
  tables inside the timer (``ours_with_construction``, ``speedup_with_construction``; pgmpy's
  building still untimed), and as the model calls it (``ours_as_model``: construction and the
  four joints' belief history). pgmpy is timed querying a chain's nodes at once and one by one;
  ``pgmpy_ms`` is the faster. All are timed interleaved, call by call in shuffled order, and
  compared by their fastest repeat, so that a change of the machine's load hits all of them
  alike; each call then starts with the caches another one left (``speedup``). ``*_warm`` times
  ours and the faster pgmpy the same way in blocks of :data:`WARM_BLOCK` calls, each call after
  a block's first finding its own caches warm (``speedup_warm``), as consecutive calls in a loop.
- ``rendered_clips``: iterations of the sequential schedule on the 28-node windows of
  ``pipelines/upper_body_multiframe.yaml`` over clips rendered by ``workbench dataset render``
  (front view, 320×240, upper framing), read from the run's recorded ``motion.Beliefs``.

Run: ``.venv/bin/python benchmarks/bp.py [--repeats N] [--clips punch,dance_b,dance_a]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from plugins.inference.bp import (
    PairwiseMarkovNetwork,
    belief_propagation,
    belief_propagation_many,
    scaled_table,
)

PIPELINE = Path(__file__).resolve().parent.parent / "pipelines/upper_body_multiframe.yaml"

WARM_BLOCK = 20
"""Calls per function in a row for the ``*_warm`` timings (:func:`timed_interleaved`)."""

JOINTS = ("elbow_l", "elbow_r", "wrist_l", "wrist_r")
LIMBS = ((0, 2), (1, 3))  # elbow_l–wrist_l, elbow_r–wrist_r


DETECTED = {"elbow_l": (9, 20), "elbow_r": (9, 20), "wrist_l": (40, 89), "wrist_r": (40, 89)}
"""Candidates per joint (ranges) of the paper's detected states (its Fig. 7(c): 9 and 88)."""

UNIFORM = dict.fromkeys(JOINTS, (400, 401))
"""Candidates per joint of a uniform 8 px grid over a person region of about 160 × 160 px."""


def arm_window(
    rng: np.random.Generator, frames: int = 7, sigma: float = 10.0, sizes=DETECTED
) -> PairwiseMarkovNetwork:
    """A window shaped like the paper's: candidate positions (pixels) per joint and frame, limb
    potentials favouring a 30 px forearm, Eq. (12) temporal potentials, noisy evidence."""
    points, unary, edges, pairwise = [], [], [], []
    for t in range(frames):
        for name in JOINTS:
            k = int(rng.integers(*sizes[name]))
            points.append(rng.uniform(0, 100, (k, 2)))
            unary.append(rng.normal(0, 1, k))
        base = 4 * t
        for a, b in LIMBS:
            d = np.linalg.norm(points[base + a][:, None] - points[base + b][None], axis=2)
            edges.append((base + a, base + b))
            pairwise.append(-((d - 30.0) ** 2) / (2 * 8.0**2))
        if t:
            for k in range(4):
                before, now = points[base - 4 + k], points[base + k]
                squared = np.sum((before[:, None] - now[None]) ** 2, axis=2)
                edges.append((base - 4 + k, base + k))
                pairwise.append(-squared / (2 * sigma**2))
    return PairwiseMarkovNetwork(unary, edges, pairwise)


def single_frame(window: PairwiseMarkovNetwork) -> PairwiseMarkovNetwork:
    """The first frame of a window alone: the tree-shaped single-frame model."""
    return PairwiseMarkovNetwork(window.log_unary[:4], window.edges[:2], window.log_pairwise[:2])


def with_wrists_edge(frame: PairwiseMarkovNetwork, rng: np.random.Generator) -> PairwiseMarkovNetwork:
    """The single frame when two wrist candidates lie within a hand of each other: the model's
    wrist_l–wrist_r edge (−3 nats for the close pairs, 0 elsewhere) makes it one chain
    elbow_l–wrist_l–wrist_r–elbow_r, still a tree."""
    left, right = (rng.uniform(0, 100, (frame.sizes[k], 2)) for k in (2, 3))
    close = np.linalg.norm(left[:, None] - right[None], axis=2) < 10.0
    return PairwiseMarkovNetwork(frame.log_unary, [*frame.edges, (2, 3)],
                                 [*frame.log_pairwise, np.where(close, -3.0, 0.0)])


def timed(function, repeats: int, setup=None) -> tuple[float, object]:
    """Median wall time (ms) of ``function(prepared)``, ``prepared = setup()`` made untimed for
    every repeat (so a solver that caches its answer is timed from scratch each time)."""
    times, result = [], None
    for _ in range(repeats):
        prepared = setup() if setup is not None else None
        start = time.perf_counter()
        result = function(prepared)
        times.append(time.perf_counter() - start)
    return float(np.median(times)) * 1e3, result


def timed_interleaved(functions: dict, repeats: int, block: int = 1) -> dict[str, dict]:
    """Per label, the fastest and median wall time (ms) of ``function(setup())`` over ``repeats``
    rounds, ``block`` calls of every function per round in a shuffled order of the functions, and
    the last result (``functions``: label → (function, setup or None); the setup untimed, before
    every call). With ``block = 1`` what runs after another finds the caches as that one left
    them: shuffled, every function follows every other (a rotation would keep the cyclic order,
    so that the label after pgmpy always ran behind pgmpy's junction-tree building and query).
    With a larger ``block`` all but a block's first call find the caches as the function itself
    left them, as ``timeit`` does, and as the arm model's three views' runs follow each other;
    the rounds still spread a change of the machine's load over all functions alike."""
    times: dict[str, list[float]] = {label: [] for label in functions}
    results: dict[str, object] = {}
    labels = list(functions)
    order = np.random.default_rng(0)
    for _ in range(repeats):
        for label in order.permutation(labels).tolist():
            function, setup = functions[label]
            for _ in range(block):
                prepared = setup() if setup is not None else None
                start = time.perf_counter()
                results[label] = function(prepared)
                times[label].append(time.perf_counter() - start)
    return {label: {"min_ms": float(np.min(t)) * 1e3, "median_ms": float(np.median(t)) * 1e3,
                    "result": results[label]} for label, t in times.items()}


def pgmpy_chains(network: PairwiseMarkovNetwork) -> list:
    """The forest as pgmpy models, one per connected chain (pgmpy's junction tree wants a
    connected graph), each with the nodes it covers."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from pgmpy.factors.discrete import DiscreteFactor
        from pgmpy.models import DiscreteMarkovNetwork

    models = []
    for component in network.components:
        edges = [(e, (i, j)) for e, (i, j) in enumerate(network.edges) if i in component]
        model = DiscreteMarkovNetwork([(f"n{i}", f"n{j}") for _, (i, j) in edges])
        model.add_factors(*(DiscreteFactor([f"n{i}"], [network.sizes[i]], np.exp(network.log_unary[i]))
                            for i in component))
        model.add_factors(*(DiscreteFactor([f"n{i}", f"n{j}"], [network.sizes[i], network.sizes[j]],
                                           np.exp(network.log_pairwise[e])) for e, (i, j) in edges))
        models.append((component, model))
    return models


def pgmpy_engines(models: list) -> list:
    """pgmpy's ``BeliefPropagation`` per chain, junction trees built (model building, untimed)."""
    from pgmpy.inference import BeliefPropagation

    return [(nodes, BeliefPropagation(model)) for nodes, model in models]


def pgmpy_marginals(engines: list, n_nodes: int, per_node: bool = False) -> list[np.ndarray]:
    """Exact marginals by pgmpy: ``query`` calibrates the junction tree and reads the marginals
    (the timed part, like our whole two-pass run), of a chain's nodes in one query
    (``joint=False``) or one query per node (``per_node``): on a chain of four the one query costs
    three times the four, on a pair the two queries twice the one."""
    marginals: list[np.ndarray] = [np.empty(0)] * n_nodes
    for nodes, engine in engines:
        if per_node:
            for i in nodes:
                marginals[i] = engine.query([f"n{i}"], show_progress=False).values
            continue
        result = engine.query([f"n{i}" for i in nodes], joint=False, show_progress=False)
        for i in nodes:
            marginals[i] = result[f"n{i}"].values
    return marginals


def other_views(window: PairwiseMarkovNetwork, rng: np.random.Generator, count: int = 2) -> list:
    """The window under other views' priors: same graph and candidates, perturbed evidence and limb
    tables; the temporal links (edges between frames) are the same arrays."""
    def perturbed(edge: tuple[int, int], table: np.ndarray) -> np.ndarray:
        same_frame = edge[0] // 4 == edge[1] // 4
        return table + rng.normal(0, 0.5, table.shape) if same_frame else table

    return [
        PairwiseMarkovNetwork([u + rng.normal(0, 0.5, len(u)) for u in window.log_unary], window.edges,
                              [perturbed(e, t) for e, t in zip(window.edges, window.log_pairwise,
                                                               strict=True)])
        for _ in range(count)
    ]


def as_model(views: list) -> list:
    """The views' networks carrying ``float32`` scaled tables, one object per distinct table (as
    the arm model caches them per frame, so that shared temporal links share their products)."""
    made: dict[int, object] = {}
    for view in views:
        for table in view.log_pairwise:
            if id(table) not in made:
                made[id(table)] = scaled_table(table, np.float32)
    return [PairwiseMarkovNetwork(v.log_unary, v.edges, v.log_pairwise,
                                  [made[id(t)] for t in v.log_pairwise]) for v in views]


def clip_iterations(clip: str, frames: int, folder: Path) -> dict:
    """BP iterations per frame of the multi-frame pipeline on a rendered clip (its recording)."""
    from workbench.pipeline import run_pipeline
    from workbench.recording import Recording, default_types

    out = folder / clip
    workbench = Path(sys.executable).with_name("workbench")
    subprocess.run([str(workbench), "dataset", "render", "--clip", clip, "--view", "front",
                    "--frames", str(frames), "--size", "320x240", "--framing", "upper",
                    "--out", str(out)], check=True, capture_output=True)
    record = folder / f"{clip}.mcap"
    run_pipeline(PIPELINE, inputs=[str(out)], record=record)
    with Recording(record, types=default_types()) as recording:
        beliefs = [m for _, _, m in recording.messages(["/pose/beliefs"]) if m.joints]
    counts = [b.iterations for b in beliefs]
    return {
        "windows": len(counts),
        "mean": round(float(np.mean(counts)), 2) if counts else None,
        "max": max(counts, default=None),
        "within_10": round(sum(c <= 10 for c in counts) / len(counts), 3) if counts else None,
        "converged": round(sum(b.converged for b in beliefs) / len(beliefs), 3) if beliefs else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--windows", type=int, default=10, help="random windows for iteration counts")
    parser.add_argument("--clips", default="punch,dance_b,dance_a",
                        help="rendered clips for iteration counts (comma-separated; empty: none)")
    parser.add_argument("--frames", type=int, default=60, help="frames per rendered clip")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    window = arm_window(rng)
    report: dict[str, object] = {"nodes": window.n_nodes, "edges": len(window.edges),
                                 "states": [min(window.sizes), max(window.sizes)]}
    for schedule in ("sequential", "flooding"):
        ms, result = timed(lambda _, s=schedule: belief_propagation(window, schedule=s, tolerance=1e-4),
                           args.repeats)
        iterations, settled, nodes = [], 0, 0
        for seed in range(args.windows):
            other_window = arm_window(np.random.default_rng(100 + seed))
            other = belief_propagation(other_window, schedule=schedule, tolerance=1e-4,
                                       max_iterations=100)
            iterations.append(other.iterations if other.converged else None)
            # Whether ten iterations already pick every node's converged state.
            ten = belief_propagation(other_window, schedule=schedule, max_iterations=10)
            settled += sum(int(np.argmax(a) == np.argmax(b))
                           for a, b in zip(ten.beliefs, other.beliefs, strict=True))
            nodes += other_window.n_nodes
        done = [i for i in iterations if i is not None]
        report[f"window_{schedule}"] = {
            "ms": round(ms, 3), "iterations": result.iterations, "converged": result.converged,
            "iterations_over_windows": iterations,
            "median_iterations": float(np.median(done)) if done else None,
            "converged_within_10": sum(1 for i in done if i <= 10) / len(iterations),
            "argmax_settled_after_10": round(settled / nodes, 4),
        }
    views = [window, *other_views(window, np.random.default_rng(2))]
    modelled = as_model(views)
    runs = timed_interleaved({
        "separate": (lambda _: [belief_propagation(v, schedule="sequential", tolerance=1e-4)
                                for v in views], None),
        "together": (lambda _: belief_propagation_many(views, tolerance=1e-4), None),
        "as_model": (lambda _: belief_propagation_many(modelled, tolerance=1e-4), None),
    }, args.repeats)
    separate_ms = runs["separate"]["min_ms"]
    report["views_together"] = {
        "views": len(views), "separate_ms": round(separate_ms, 3),
        "together_ms": round(runs["together"]["min_ms"], 3),
        "speedup": round(separate_ms / runs["together"]["min_ms"], 2),
        "as_model_ms": round(runs["as_model"]["min_ms"], 3),
        "as_model_speedup": round(separate_ms / runs["as_model"]["min_ms"], 2),
        "as_model_max_belief_difference": float(max(
            np.max(np.abs(a - b)) for alone, joint in zip(runs["separate"]["result"],
                                                          runs["as_model"]["result"], strict=True)
            for a, b in zip(alone.beliefs, joint.beliefs, strict=True))),
    }
    detected = single_frame(arm_window(np.random.default_rng(1), frames=1, sizes=DETECTED))
    frames = {
        "single_frame": detected,
        "single_frame_wrists_edge": with_wrists_edge(detected, np.random.default_rng(3)),
        "single_frame_uniform_grid": single_frame(arm_window(np.random.default_rng(1), frames=1,
                                                             sizes=UNIFORM)),
    }
    for label, frame in frames.items():
        as_probabilities = PairwiseMarkovNetwork(frame.log_unary, frame.edges, frame.log_pairwise,
                                                 [scaled_table(t) for t in frame.log_pairwise])
        models = pgmpy_chains(frame)
        tables = (list(frame.log_unary), list(frame.edges), list(frame.log_pairwise))
        runs_of = {
            "ours": (lambda _, f=as_probabilities: belief_propagation(f, schedule="tree"), None),
            "ours_log_tables": (lambda _, f=frame: belief_propagation(f, schedule="tree"), None),
            "ours_with_construction": (lambda _, t=tables: belief_propagation(
                PairwiseMarkovNetwork(*t), schedule="tree"), None),
            "ours_as_model": (lambda _, t=tables: belief_propagation(
                PairwiseMarkovNetwork(*t), schedule="tree", record=range(4)), None),
            "pgmpy": (lambda engines, f=frame: pgmpy_marginals(engines, f.n_nodes),
                      lambda m=models: pgmpy_engines(m)),
            "pgmpy_per_node": (lambda engines, f=frame: pgmpy_marginals(engines, f.n_nodes, True),
                               lambda m=models: pgmpy_engines(m)),
        }
        runs = timed_interleaved(runs_of, max(args.repeats, 50))
        best = min(("pgmpy", "pgmpy_per_node"), key=lambda run: runs[run]["min_ms"])
        pgmpy_ms, reference = runs[best]["min_ms"], runs[best]["result"]
        warm = timed_interleaved({"ours": runs_of["ours"], best: runs_of[best]},
                                 max(args.repeats, 50) // WARM_BLOCK + 1, WARM_BLOCK)
        ours = ("ours", "ours_log_tables", "ours_with_construction", "ours_as_model")
        report[label] = {
            "states": list(frame.sizes), "edges": [list(e) for e in frame.edges],
            **{f"{run}_ms": round(runs[run]["min_ms"], 4) for run in ours},
            "pgmpy_ms": round(pgmpy_ms, 3),
            "pgmpy_one_query_ms": round(runs["pgmpy"]["min_ms"], 3),
            "pgmpy_per_node_ms": round(runs["pgmpy_per_node"]["min_ms"], 3),
            "speedup": round(pgmpy_ms / runs["ours"]["min_ms"], 1),
            "speedup_log_tables": round(pgmpy_ms / runs["ours_log_tables"]["min_ms"], 1),
            "speedup_with_construction": round(pgmpy_ms / runs["ours_with_construction"]["min_ms"], 1),
            "speedup_of_medians": round(runs[best]["median_ms"] / runs["ours"]["median_ms"], 1),
            "ours_warm_ms": round(warm["ours"]["min_ms"], 4),
            "pgmpy_warm_ms": round(warm[best]["min_ms"], 3),
            "speedup_warm": round(warm[best]["min_ms"] / warm["ours"]["min_ms"], 1),
            "max_abs_difference": float(max(
                np.max(np.abs(a - b)) for run in ours
                for a, b in zip(runs[run]["result"].beliefs, reference, strict=True))),
        }
    clips = [c for c in args.clips.split(",") if c]
    if clips:
        with tempfile.TemporaryDirectory() as folder:
            report["rendered_clips"] = {c: clip_iterations(c, args.frames, Path(folder)) for c in clips}
    report["load_average"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
