"""Batch benchmark: clips/s on 1 and 2 Dask workers (the speed-up), the local and process-pool
executors beside them, and what the Dask executor costs over local for a single clip.

Prints one JSON object. Run: ``.venv/bin/python benchmarks/batch.py [--clips 8] [--frames 100] [--ms 10] [--repeats 3]``.

The workload is CPU-bound and the same for every executor: each clip is a file of frame seeds and
every frame costs ``--ms`` milliseconds of pure-Python work, so the measured speed-up is that of
the executor, not of I/O. This module is also the plugin that provides those nodes: the benchmark
registers it under an entry point (a dist-info in a temporary folder on PYTHONPATH), so the
spawned worker processes load it exactly as they would a third-party plugin.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import json
import multiprocessing
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, ClassVar

from pydantic import BaseModel, ConfigDict, Field

from workbench import Input, Kind, Message, Node, Output, hookimpl

PLUGIN_NAME = "benchbatch"


class Seed(Message):
    type_name: ClassVar[str] = "benchbatch.Seed"
    value: int


class SeedsParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    path: str


class Seeds(Node):
    """One frame per line of the clip file (an integer seed each)."""

    name: ClassVar[str] = "benchbatch.seeds"
    kind: ClassVar[Kind] = Kind.SOURCE
    outputs = {"seed": Output(Seed)}
    Params = SeedsParams

    def frames(self) -> Iterator[tuple[int, dict[str, Message]]]:
        for index, line in enumerate(Path(self.params.path).read_text().split()):
            yield index * 40_000_000, {"seed": Seed(value=int(line))}


class BurnParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    iterations: int = Field(100_000, ge=1)


class Burn(Node):
    """``iterations`` steps of a linear congruential generator from the frame's seed."""

    name: ClassVar[str] = "benchbatch.burn"
    inputs = {"seed": Input(Seed)}
    outputs = {"seed": Output(Seed)}
    Params = BurnParams

    def process(self, frame: int, seed: Seed) -> dict[str, Message]:
        return {"seed": Seed(value=burn(seed.value, self.params.iterations))}


def burn(state: int, iterations: int) -> int:
    """The benchmark's unit of CPU work: steps of a linear congruential generator."""
    for _ in range(iterations):
        state = (state * 1103515245 + 12345) & 0x7FFFFFFF
    return state


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    register(Seeds)
    register(Burn)


@hookimpl
def register_message_types(register):  # type: ignore[no-untyped-def]
    register(Seed)


SPEC = """\
name: batch-benchmark
inputs:
  clip: a file of frame seeds
nodes:
  - id: seeds
    plugin: benchbatch.seeds
    params: {path: "${input.clip}"}
  - id: burn
    plugin: benchbatch.burn
    in: {seed: seeds.seed}
    params: {iterations: ITERATIONS}
"""


def _register_this_module(root: Path) -> None:
    """Make this module the ``benchbatch`` plugin here and in every worker process spawned later."""
    site = root / "site"
    dist = site / "workbench_benchbatch-0.1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: workbench-benchbatch\nVersion: 0.1.0\n")
    module = Path(__file__).stem
    (dist / "entry_points.txt").write_text(f"[workbench.plugins]\n{PLUGIN_NAME} = {module}\n")
    paths = [str(site), str(Path(__file__).resolve().parent), os.environ.get("PYTHONPATH", "")]
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in paths if p)
    os.environ["WORKBENCH_PLUGINS"] = PLUGIN_NAME
    sys.path[:0] = [str(site)]


def _iterations_per_ms() -> float:
    """How many burn steps this machine does per millisecond (so ``--ms`` means milliseconds)."""
    steps = 200_000
    start = time.perf_counter()
    burn(1, steps)
    return steps / ((time.perf_counter() - start) * 1000)


def _timed_burn(iterations: int) -> float:
    start = time.perf_counter()
    burn(1, iterations)
    return time.perf_counter() - start


def _raw_speedup(iterations: int) -> float:
    """What two processes gain over one on this machine now, with no executor at all.

    Other processes may be using the cores: this is the ceiling for the Dask speed-up measured
    in the same run.
    """
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(_timed_burn, [1, 1]))  # start both workers outside the timing
        alone = pool.submit(_timed_burn, iterations).result()
        together = max(pool.map(_timed_burn, [iterations, iterations]))
    return 2 * alone / together


def _clips(folder: Path, count: int, frames: int) -> list[str]:
    folder.mkdir()
    paths = []
    for index in range(count):
        path = folder / f"clip{index:02d}.txt"
        path.write_text("\n".join(str(index * 1000 + f) for f in range(frames)) + "\n")
        paths.append(str(path))
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clips", type=int, default=8)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--ms", type=float, default=10.0, help="CPU milliseconds per frame")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)

    from workbench.batch import BatchSummary, local_cluster, run_batch

    with tempfile.TemporaryDirectory(prefix="workbench-batch-bench-") as temporary:
        root = Path(temporary)
        _register_this_module(root)
        iterations = max(1, round(args.ms * _iterations_per_ms()))
        spec = root / "bench.yaml"
        spec.write_text(SPEC.replace("ITERATIONS", str(iterations)))
        clips = _clips(root / "clips", args.clips, args.frames)
        runs = iter(range(1_000_000))

        def batch(inputs: list[str], **options: Any) -> tuple[float, BatchSummary]:
            out = root / f"out{next(runs)}"  # a fresh folder: a rerun would resume, not recompute
            start = time.perf_counter()
            summary = run_batch(spec, inputs, out, progress=False, notify=lambda _: None, **options)
            seconds = time.perf_counter() - start
            if summary.counts()["ok"] != len(inputs):
                raise RuntimeError(f"benchmark batch failed: {summary.to_json()}")
            return seconds, summary

        def rate(seconds: float, summary: BatchSummary) -> dict[str, float]:
            # busy_s: the time the jobs themselves ran; the rest of `seconds` is the executor's.
            busy = sum(job.seconds or 0.0 for job in summary.jobs)
            return {
                "seconds": round(seconds, 3), "clips_per_s": round(len(summary.jobs) / seconds, 3),
                "busy_s": round(busy, 3),
            }

        def best(runs: list[tuple[float, BatchSummary]]) -> dict[str, float]:
            # Other processes share the machine: the fastest repeat is the least disturbed one.
            return rate(*min(runs, key=lambda run: run[0]))

        with contextlib.ExitStack() as stack:
            addresses = {}
            for workers in (1, 2):
                # The cluster `--executor dask` starts, started here so that the timings leave out
                # its start-up (`one_clip.dask_with_cluster_start_s` includes it).
                cluster = stack.enter_context(local_cluster(workers, retries=2))
                addresses[workers] = cluster.scheduler_address
                # Warm every worker (imports, plugin registry) outside the timings.
                batch(clips[:workers], executor="dask", scheduler=addresses[workers])
            # Repeats alternate between the executors, so a change in the machine's load
            # disturbs them alike.
            timed: dict[str, list[tuple[float, BatchSummary]]] = collections.defaultdict(list)
            probes = []
            for _ in range(args.repeats):
                probes.append(_raw_speedup(iterations * args.frames))
                timed["local"].append(batch(clips, executor="local"))
                for workers in (1, 2):
                    timed[f"dask_{workers}"].append(
                        batch(clips, executor="dask", scheduler=addresses[workers])
                    )
                timed["process_2"].append(batch(clips, executor="process", workers=2))
                timed["one_local"].append(batch(clips[:1], executor="local"))
                timed["one_dask_warm"].append(batch(clips[:1], executor="dask", scheduler=addresses[1]))
        timed["one_dask_cold"].append(batch(clips[:1], executor="dask", workers=1))

    results = {name: best(runs) for name, runs in timed.items()}
    speedup = results["dask_1"]["seconds"] / results["dask_2"]["seconds"]
    ceiling = max(probes)
    one_local = results["one_local"]["seconds"]
    report = {
        "benchmark": "batch",
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "repeats": args.repeats,
        "workload": {
            "clips": args.clips, "frames_per_clip": args.frames, "cpu_ms_per_frame": args.ms,
            "burn_iterations": iterations,
        },
        "local": results["local"],
        "process_2_workers": results["process_2"],
        "dask_1_worker": results["dask_1"],
        "dask_2_workers": results["dask_2"],
        "dask_speedup_2_vs_1": round(speedup, 3),
        "dask_speedup_target": 1.7,
        "raw_two_process_speedup": round(ceiling, 3),
        # Each repeat's own ratios (its 1- and 2-worker runs follow each other): their spread shows
        # how much the machine's other load moved the best-of figures above.
        "dask_speedup_per_repeat": [
            round(one[0] / two[0], 3) for one, two in zip(timed["dask_1"], timed["dask_2"], strict=True)
        ],
        "raw_two_process_speedup_per_repeat": [round(probe, 3) for probe in probes],
        "dask_speedup_of_raw": round(speedup / ceiling, 3),
        "one_clip": {
            "local_s": one_local,
            "dask_warm_cluster_s": results["one_dask_warm"]["seconds"],
            "dask_with_cluster_start_s": results["one_dask_cold"]["seconds"],
            "dask_overhead_warm_s": round(results["one_dask_warm"]["seconds"] - one_local, 3),
            "dask_overhead_with_cluster_start_s": round(
                results["one_dask_cold"]["seconds"] - one_local, 3
            ),
        },
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
