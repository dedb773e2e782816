"""Belief propagation speed and convergence, against pgmpy, in one run; prints JSON.

- ``window``: loopy BP on paper 000's multi-frame window (7 frames × 4 arm joints = 28 nodes,
  9…88 candidates per node), sequential and flooding schedules: time per run, iterations to a
  largest message change below 1e-4 over random windows, and how many nodes' most believed state
  ten iterations already give.
- ``single_frame``: the tree-shaped single-frame model (two elbow–wrist chains), our exact tree
  schedule against pgmpy's exact ``BeliefPropagation`` on the same factors (models built before
  timing): time, ratio, agreement; with detected-size and uniform-grid-size state sets.

Run: ``.venv/bin/python benchmarks/bp.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np

from plugins.inference.bp import PairwiseMarkovNetwork, belief_propagation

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


def timed(function, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return float(np.median(times)) * 1e3, result


def pgmpy_chains(network: PairwiseMarkovNetwork) -> list:
    """The forest as pgmpy models, one per chain: pgmpy's junction tree wants a connected graph."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from pgmpy.factors.discrete import DiscreteFactor
        from pgmpy.models import DiscreteMarkovNetwork

    models = []
    for (i, j), table in zip(network.edges, network.log_pairwise, strict=True):
        model = DiscreteMarkovNetwork([(f"n{i}", f"n{j}")])
        model.add_factors(
            DiscreteFactor([f"n{i}"], [network.sizes[i]], np.exp(network.log_unary[i])),
            DiscreteFactor([f"n{j}"], [network.sizes[j]], np.exp(network.log_unary[j])),
            DiscreteFactor([f"n{i}", f"n{j}"], [network.sizes[i], network.sizes[j]], np.exp(table)),
        )
        models.append(((i, j), model))
    return models


def pgmpy_marginals(models: list, n_nodes: int) -> list[np.ndarray]:
    """Exact marginals by pgmpy's ``BeliefPropagation`` (its calibration is the timed part)."""
    from pgmpy.inference import BeliefPropagation

    marginals: list[np.ndarray] = [np.empty(0)] * n_nodes
    for (i, j), model in models:
        result = BeliefPropagation(model).query([f"n{i}", f"n{j}"], joint=False, show_progress=False)
        marginals[i], marginals[j] = result[f"n{i}"].values, result[f"n{j}"].values
    return marginals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--windows", type=int, default=10, help="random windows for iteration counts")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    window = arm_window(rng)
    report: dict[str, object] = {"nodes": window.n_nodes, "edges": len(window.edges),
                                 "states": [min(window.sizes), max(window.sizes)]}
    for schedule in ("sequential", "flooding"):
        ms, result = timed(lambda s=schedule: belief_propagation(window, schedule=s, tolerance=1e-4),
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
    for label, sizes in (("single_frame", DETECTED), ("single_frame_uniform_grid", UNIFORM)):
        frame = single_frame(arm_window(np.random.default_rng(1), frames=1, sizes=sizes))
        ours_ms, ours = timed(lambda f=frame: belief_propagation(f, schedule="tree"), args.repeats)
        models = pgmpy_chains(frame)
        pgmpy_ms, reference = timed(lambda f=frame, m=models: pgmpy_marginals(m, f.n_nodes),
                                    args.repeats)
        report[label] = {
            "states": list(frame.sizes),
            "ours_ms": round(ours_ms, 4),
            "pgmpy_ms": round(pgmpy_ms, 3),
            "speedup": round(pgmpy_ms / ours_ms, 1),
            "max_abs_difference": float(max(np.max(np.abs(a - b))
                                            for a, b in zip(ours.beliefs, reference, strict=True))),
        }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
