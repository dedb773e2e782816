"""Batches: one pipeline run per job — a clip, a sweep point, an A/B variant — run in-process, in a
process pool, or on a Dask cluster, each job recording its own MCAP.

A job records to ``<name>.partial.mcap`` and renames it to ``<name>.mcap`` only when its run ends
well, so a recording under its final name is always a finished run. Rerunning a batch skips a job
(*resume*) whose final recording is complete and carries the job's *fingerprint* — the identities
of its nodes (plugin, version, params, upstream), its frame limit and the content of its input
files — and recomputes every other job: failed, interrupted or killed runs, changed specs or inputs.
``OUT/summary.json`` is rewritten (atomically) whenever a job ends, so an interrupted batch still
leaves an accurate one.

Faults. A job's own failure — an unreadable input, a node that raises: any :class:`WorkbenchError`
— is its outcome, reported in the summary while the other jobs go on; it is not retried, since it
would fail the same way again. Anything else is retried: on Dask by the scheduler itself (the
task's ``retries`` for unexpected exceptions, the scheduler's ``allowed-failures`` for a worker that
died while running it), in the process pool by resubmitting the jobs of a pool that broke.
"""

from __future__ import annotations

import collections
import contextlib
import hashlib
import json
import multiprocessing
import os
import re
import socket
import sys
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import wait as futures_wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from workbench.errors import WorkbenchError
from workbench.pipeline import load_graph, run_pipeline
from workbench.recording import Recording

ExecutorName = Literal["local", "process", "dask"]
JobStatus = Literal["pending", "ok", "failed", "skipped"]
ProgressCallback = Callable[["JobResult"], None]

FINGERPRINT_KEY = "batch.fingerprint"
"""The key of the job fingerprint in a recording's ``workbench`` metadata record."""

SUMMARY_NAME = "summary.json"


@dataclass(frozen=True)
class Job:
    """One pipeline run of a batch: ``run_pipeline(spec, inputs=..., overrides=..., record=...)``.

    ``name`` is unique within the batch and names the job in the summary; ``inputs`` are
    ``--input`` words (``PATH`` or ``NAME=PATH``), ``overrides`` ``--set`` words.
    """

    name: str
    spec: Path
    inputs: tuple[str, ...]
    record: Path
    overrides: tuple[str, ...] = ()
    max_frames: int | None = None

    @property
    def partial_record(self) -> Path:
        """Where the run records until it has ended well."""
        return self.record.with_name(f"{self.record.stem}.partial{self.record.suffix}")


@dataclass
class JobResult:
    """The outcome of one job, as the summary reports it."""

    name: str
    inputs: list[str]
    status: JobStatus = "pending"
    recording: str | None = None
    error: str | None = None
    error_type: str | None = None
    exit_code: int | None = None
    frames: int | None = None
    seconds: float | None = None
    worker: str | None = None

    @property
    def fps(self) -> float | None:
        if self.frames is None or not self.seconds:
            return None
        return self.frames / self.seconds

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "input": self.inputs[0] if self.inputs else None,
            "inputs": self.inputs,
            "status": self.status,
            "recording": self.recording,
            "error": self.error,
            "error_type": self.error_type,
            "exit_code": self.exit_code,
            "frames": self.frames,
            "seconds": self.seconds,
            "fps": self.fps,
            "worker": self.worker,
        }


@dataclass
class BatchSummary:
    """Every job's outcome, in job order; written to ``out_dir/summary.json``."""

    executor: ExecutorName
    out_dir: Path
    jobs: list[JobResult]
    seconds: float = 0.0
    interrupted: bool = False
    dashboard: str | None = None
    _index: dict[str, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._index = {job.name: i for i, job in enumerate(self.jobs)}

    @property
    def path(self) -> Path:
        return self.out_dir / SUMMARY_NAME

    def counts(self) -> dict[JobStatus, int]:
        statuses: tuple[JobStatus, ...] = ("ok", "failed", "skipped", "pending")
        return {s: sum(1 for job in self.jobs if job.status == s) for s in statuses}

    @property
    def exit_code(self) -> int:
        """0 when no job failed, else the highest exit code among the failures (1 or 2)."""
        return max((job.exit_code or 1 for job in self.jobs if job.status == "failed"), default=0)

    def job(self, name: str) -> JobResult:
        return self.jobs[self._index[name]]

    def update(self, result: JobResult) -> None:
        self.jobs[self._index[result.name]] = result

    def to_json(self) -> dict[str, Any]:
        ran = [job for job in self.jobs if job.status in ("ok", "failed")]
        return {
            "executor": self.executor,
            "out_dir": str(self.out_dir),
            "seconds": self.seconds,
            "clips_per_second": len(ran) / self.seconds if ran and self.seconds > 0 else None,
            "interrupted": self.interrupted,
            "dashboard": self.dashboard,
            "counts": self.counts(),
            "jobs": [job.to_json() for job in self.jobs],
        }

    def table(self) -> str:
        """The summary as the CLI prints it: one row per job (its error last), then the totals."""
        rows = [("job", "status", "frames", "fps")] + [
            (
                job.name, job.status, "" if job.frames is None else str(job.frames),
                "" if job.fps is None else f"{job.fps:.1f}",
            )
            for job in self.jobs
        ]
        widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
        errors = ["error", *(job.error or "" for job in self.jobs)]
        lines = [
            "  ".join([*(cell.ljust(w) for cell, w in zip(row, widths, strict=True)), error]).rstrip()
            for row, error in zip(rows, errors, strict=True)
        ]
        lines.insert(1, "  ".join("-" * w for w in [*widths, len("error")]))
        counts = ", ".join(f"{n} {status}" for status, n in self.counts().items() if n)
        state = "interrupted" if self.interrupted else "done"
        lines.append(f"batch {state}: {counts} in {self.seconds:.1f} s; summary in {self.path}")
        return "\n".join(lines)

    def write(self) -> None:
        """Replace ``summary.json`` in one step, so a reader never sees half of it."""
        temporary = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        temporary.write_text(json.dumps(self.to_json(), indent=2) + "\n")
        os.replace(temporary, self.path)


# --- planning ------------------------------------------------------------------------------------


def _sanitised(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "clip"


def clip_names(inputs: Sequence[str]) -> list[str]:
    """A file-name-safe name per input path: its stem, made unique by its parent folders.

    ``a/walk.mp4, b/run.mp4`` -> ``walk, run``; ``walk/video.mp4, run/video.mp4`` ->
    ``walk-video, run-video``. The same path twice is an error, not two jobs.
    """
    paths = [Path(p).resolve() for p in inputs]
    if len(set(paths)) != len(paths):
        repeated = next(str(p) for p in paths if paths.count(p) > 1)
        raise ValueError(f"input '{repeated}' is given more than once")
    # Grow each name by one parent folder at a time while it collides with another input's.
    stems = [p.name if p.is_dir() else p.stem for p in paths]
    depths = [0] * len(paths)

    def name(i: int) -> str:
        parents = paths[i].parent.parts[-depths[i]:] if depths[i] else ()
        return _sanitised("-".join([*parents, stems[i]]))

    names = [name(i) for i in range(len(paths))]
    while len(set(names)) < len(names):
        grown = False
        for i, candidate in enumerate(names):
            if names.count(candidate) > 1 and depths[i] < len(paths[i].parent.parts) - 1:
                depths[i] += 1
                grown = True
        names = [name(i) for i in range(len(paths))]
        if not grown:  # only sanitising made them collide: number the rest
            seen: dict[str, int] = {}
            for i, candidate in enumerate(names):
                seen[candidate] = seen.get(candidate, 0) + 1
                if seen[candidate] > 1:
                    names[i] = f"{candidate}-{seen[candidate]}"
    return names


def clip_jobs(
    spec: Path,
    inputs: Sequence[str],
    out_dir: Path,
    *,
    overrides: Sequence[str] = (),
    max_frames: int | None = None,
) -> list[Job]:
    """One job per input path, recording to ``out_dir/<clip name>.mcap`` (absolute paths, so a
    worker on another machine with the same shared file system finds them)."""
    out_dir = out_dir.resolve()
    return [
        Job(
            name=name, spec=spec.resolve(), inputs=(str(Path(path).resolve()),),
            record=out_dir / f"{name}.mcap", overrides=tuple(overrides), max_frames=max_frames,
        )
        for name, path in zip(clip_names(inputs), inputs, strict=True)
    ]


def _hash_file_tree(path: Path, digest: Any) -> None:
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file in files:
        digest.update(file.name.encode())
        with file.open("rb") as handle:
            for block in iter(lambda h=handle: h.read(1 << 20), b""):  # type: ignore[misc]
                digest.update(block)


def job_fingerprint(job: Job) -> str:
    """What a recording must carry for a rerun to skip ``job``: see the module docstring.

    Raises the job's :class:`WorkbenchError` when its spec or inputs cannot be loaded.
    """
    graph, bound = load_graph(job.spec, inputs=job.inputs, overrides=job.overrides)
    digest = hashlib.sha256()
    identities = {node: graph.nodes[node].identity for node in graph.order}
    digest.update(json.dumps([identities, job.max_frames], sort_keys=True).encode())
    for name in sorted(bound):
        digest.update(name.encode())
        path = Path(bound[name])
        if path.exists():
            _hash_file_tree(path, digest)
    return digest.hexdigest()[:32]


def _already_done(job: Job, fingerprint: str) -> JobResult | None:
    """The skipped result of ``job`` when its recording is complete and has its fingerprint."""
    if not job.record.exists():
        return None
    try:
        with Recording(job.record) as recording:
            recorded = recording.metadata.get("workbench", {}).get(FINGERPRINT_KEY)
            if not recording.complete or recorded != fingerprint:
                return None
            # One message per output port per frame: any data channel's count is the frame count.
            frames = max(
                (c.message_count for c in recording.channels() if not c.topic.endswith("/_timing")),
                default=0,
            )
    except WorkbenchError:
        return None
    return JobResult(job.name, list(job.inputs), "skipped", recording=str(job.record), frames=frames)


# --- running one job ---------------------------------------------------------------------------


def run_job(job: Job, fingerprint: str) -> JobResult:
    """Run ``job`` here (this process, a pool worker or a Dask worker) and say how it went.

    A :class:`WorkbenchError` becomes a failed result; any other exception propagates so that the
    executor retries the job. An interrupted run raises :class:`KeyboardInterrupt`.
    """
    partial = job.partial_record
    partial.unlink(missing_ok=True)  # a failure before the recorder opens must not show an old one
    where = f"{socket.gethostname()}:{os.getpid()}"
    try:
        result = run_pipeline(
            job.spec, inputs=job.inputs, overrides=job.overrides, record=partial,
            max_frames=job.max_frames, metadata={"batch.job": job.name, FINGERPRINT_KEY: fingerprint},
        )
    except WorkbenchError as error:
        return JobResult(
            job.name, list(job.inputs), "failed",
            recording=str(partial) if partial.exists() else None,
            error=str(error), error_type=type(error).__name__, exit_code=error.exit_code,
            worker=where,
        )
    if result.interrupted:
        raise KeyboardInterrupt
    os.replace(partial, job.record)
    return JobResult(
        job.name, list(job.inputs), "ok", recording=str(job.record), exit_code=0,
        frames=result.frames, seconds=result.seconds, worker=where,
    )


def _crashed(job: Job, error: BaseException) -> JobResult:
    """A job whose retries ran out on something other than its own WorkbenchError."""
    detail = str(error) or type(error).__name__
    partial = job.partial_record
    return JobResult(
        job.name, list(job.inputs), "failed", recording=str(partial) if partial.exists() else None,
        error=f"job '{job.name}' crashed: {detail}", error_type=type(error).__name__, exit_code=1,
    )


# --- executors -----------------------------------------------------------------------------------

Pending = list[tuple[Job, str]]


def _run_local(pending: Pending, done: Callable[[JobResult], None]) -> None:
    for job, fingerprint in pending:
        done(run_job(job, fingerprint))


def _run_process_pool(
    pending: Pending, workers: int, retries: int, done: Callable[[JobResult], None]
) -> None:
    # "spawn": workers start clean whatever threads this process runs, as Dask's workers do, and
    # find plugins the same way (entry points on PYTHONPATH), not through inherited state.
    context = multiprocessing.get_context("spawn")
    queue = collections.deque(pending)
    failures: dict[str, int] = {}

    def failed(job: Job, fingerprint: str, error: BaseException) -> None:
        failures[job.name] = failures.get(job.name, 0) + 1
        if failures[job.name] <= retries:
            queue.appendleft((job, fingerprint))
        else:
            done(_crashed(job, error))

    while queue:
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            # At most one job per worker in flight: when a worker dies the pool breaks and fails
            # every job in flight, and each of those was running, so each is charged one failure
            # (a job merely queued behind the culprit would otherwise be charged too).
            running: dict[Future[JobResult], tuple[Job, str]] = {}
            try:
                while queue or running:
                    while queue and len(running) < workers:
                        job, fingerprint = queue.popleft()
                        running[pool.submit(run_job, job, fingerprint)] = (job, fingerprint)
                    finished, _ = futures_wait(running, return_when=FIRST_COMPLETED)
                    broken = False
                    for future in finished:
                        job, fingerprint = running.pop(future)
                        try:
                            result = future.result()
                        except BrokenProcessPool as error:
                            broken = True
                            failed(job, fingerprint, error)
                            continue
                        except Exception as error:
                            failed(job, fingerprint, error)
                            continue
                        done(result)
                    if broken:
                        for future in futures_wait(running).done:
                            failed(*running[future], future.exception() or BrokenProcessPool())
                        break  # this pool is dead: the next one takes the queue
            except KeyboardInterrupt:
                pool.shutdown(wait=False, cancel_futures=True)
                raise


# A batch's own cluster runs one long CPU-bound job per single-threaded worker, a worker per core,
# with the scheduler and the nannies in this process: with every core running a job, whatever else
# the cluster does comes out of the jobs' time. Dask's defaults wake every server 50 times a second
# to time its event loop and each worker 100 times a second to sample its task's stack: CPU worth
# 10–14% of the jobs' own with 2 workers busy, 2–3% with these (notes/batch.md). Read at start.
QUIET_CLUSTER_CONFIG: dict[str, object] = {
    "distributed.worker.profile.enabled": False,  # the dashboard's profile tab, every 10 ms
    "distributed.admin.tick.interval": "1s",  # only reports an event loop blocked for > 3 s
    "distributed.worker.memory.monitor-interval": "500ms",  # pause/spill/kill checks, was 100 ms
    "distributed.admin.system-monitor.interval": "2s",  # the dashboard's CPU/memory plots
}


def local_cluster(workers: int, retries: int) -> Any:
    """A started ``LocalCluster`` of ``workers`` single-threaded worker processes on loopback, as
    ``--executor dask`` without ``--scheduler`` runs on (close it, or use it as a context manager).

    A job whose worker died while running it is rerun elsewhere up to ``retries`` times before it
    is reported as ``KilledWorker`` (the scheduler's ``allowed-failures``).
    """
    import dask
    from distributed import LocalCluster

    with dask.config.set({**QUIET_CLUSTER_CONFIG, "distributed.scheduler.allowed-failures": retries}):
        return LocalCluster(  # type: ignore[no-untyped-call]
            n_workers=workers, threads_per_worker=1, processes=True,
            host="127.0.0.1", dashboard_address="127.0.0.1:0",
        )


@contextlib.contextmanager
def _dask_client(scheduler: str | None, workers: int, retries: int) -> Iterator[Any]:
    from distributed import Client

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=30)  # type: ignore[no-untyped-call]
        except (OSError, TimeoutError) as error:
            raise WorkbenchError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from error
        with client:
            yield client
        return
    with local_cluster(workers, retries) as cluster, Client(cluster) as client:  # type: ignore[no-untyped-call]
        yield client


def _dashboard(client: Any) -> str | None:
    """The dashboard's address, unless the scheduler was started without one."""
    services = client.scheduler_info().get("services", {})
    return str(client.dashboard_link) if "dashboard" in services else None


def _run_dask(
    pending: Pending,
    scheduler: str | None,
    workers: int,
    retries: int,
    done: Callable[[JobResult], None],
    started: Callable[[str | None], None],
) -> None:
    from distributed import as_completed

    with _dask_client(scheduler, workers, retries) as client:
        started(_dashboard(client))
        batch = uuid.uuid4().hex[:8]
        submitted = {
            client.submit(
                run_job, job, fingerprint, key=f"run_job-{job.name}-{batch}", retries=retries
            ): job
            for job, fingerprint in pending
        }
        try:
            for future in as_completed(submitted):  # type: ignore[no-untyped-call]
                job = submitted[future]
                try:
                    result = future.result()
                except Exception as error:  # retries ran out, or the worker died too often
                    result = _crashed(job, error)
                done(result)
        except KeyboardInterrupt:
            client.cancel(list(submitted))
            raise


# --- the batch -----------------------------------------------------------------------------------


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


class _ProgressBar:
    """A tqdm bar of jobs done on a TTY (and/or the caller's callback per finished job)."""

    def __init__(self, progress: bool | ProgressCallback, total: int, already: int) -> None:
        self.callback = progress if callable(progress) else None
        self.bar: Any = None
        if progress is True and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=already, unit="clip", desc="batch", file=sys.stderr)
        self.failed = 0

    def finished(self, result: JobResult) -> None:
        if self.callback is not None:
            self.callback(result)
        if self.bar is not None:
            self.failed += result.status == "failed"
            if self.failed:
                self.bar.set_postfix(failed=self.failed)
            self.bar.update(1)

    def notice(self, text: str, notify: Callable[[str], None]) -> None:
        """Pass ``text`` to ``notify`` with the bar lifted off the terminal while it writes."""
        if self.bar is None:
            notify(text)
            return
        with self.bar.external_write_mode(file=sys.stderr):
            notify(text)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _check_jobs(jobs: Sequence[Job]) -> None:
    for attribute in ("name", "record"):
        values = [getattr(job, attribute) for job in jobs]
        if len(set(values)) != len(values):
            repeated = next(v for v in values if values.count(v) > 1)
            raise ValueError(f"two jobs share the {attribute} '{repeated}'")
    # A spec that does not load fails every job the same way: say so once, before running any.
    for spec, overrides in dict.fromkeys((job.spec, job.overrides) for job in jobs):
        load_graph(spec, overrides=overrides, require_inputs=False)


def run_jobs(
    jobs: Sequence[Job],
    out_dir: Path,
    *,
    executor: ExecutorName = "local",
    scheduler: str | None = None,
    workers: int | None = None,
    retries: int = 2,
    progress: bool | ProgressCallback = True,
    notify: Callable[[str], None] = _stderr,
) -> BatchSummary:
    """Run ``jobs``, skipping those already done, and write ``out_dir/summary.json`` as they end.

    ``executor``: ``local`` runs the jobs one after the other in this process; ``process`` in a
    pool of ``workers`` processes; ``dask`` on a ``LocalCluster`` of ``workers`` single-threaded
    worker processes on loopback, or, given ``scheduler`` (``tcp://host:port``), on that cluster.
    ``workers`` defaults to the CPU count (at most one per job). ``progress``: a tqdm bar on a
    TTY when True, or a callback per finished job. ``notify`` receives one-line notices (the
    dashboard address).

    Raises :class:`~workbench.errors.SpecError` before running anything when a spec does not load,
    ``ValueError`` for jobs sharing a name or a recording, or a ``scheduler`` without ``dask``.
    A Ctrl-C stops the batch: the summary says ``interrupted`` and unfinished jobs stay pending.
    """
    if scheduler is not None and executor != "dask":
        raise ValueError(f"a scheduler address needs the dask executor, not '{executor}'")
    if retries < 0:
        raise ValueError(f"retries must not be negative, got {retries}")
    started = time.perf_counter()
    _check_jobs(jobs)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = BatchSummary(executor, out_dir, [JobResult(job.name, list(job.inputs)) for job in jobs])
    pending: Pending = []
    for job in jobs:
        try:
            fingerprint = job_fingerprint(job)
        except WorkbenchError as error:
            summary.update(JobResult(
                job.name, list(job.inputs), "failed", error=str(error),
                error_type=type(error).__name__, exit_code=error.exit_code,
            ))
            continue
        skipped = _already_done(job, fingerprint)
        if skipped is not None:
            summary.update(skipped)
            continue
        # A recording under the final name that does not match is stale: it must not outlive
        # this run whatever its outcome.
        job.record.unlink(missing_ok=True)
        pending.append((job, fingerprint))
    summary.write()

    bar = _ProgressBar(progress, len(jobs), len(jobs) - len(pending))

    def finished(result: JobResult) -> None:
        summary.update(result)
        summary.seconds = time.perf_counter() - started
        summary.write()
        bar.finished(result)

    def cluster_up(dashboard: str | None) -> None:
        summary.dashboard = dashboard
        if dashboard is not None:
            bar.notice(f"Dask dashboard: {dashboard}", notify)

    count = workers or max(1, min(len(pending), os.cpu_count() or 1))
    try:
        if executor == "local":
            _run_local(pending, finished)
        elif not pending:
            pass  # a pool or a cluster is only worth starting for work to do
        elif executor == "process":
            _run_process_pool(pending, count, retries, finished)
        else:
            _run_dask(pending, scheduler, count, retries, finished, cluster_up)
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        bar.close()
        summary.seconds = time.perf_counter() - started
        summary.write()
    return summary


def run_batch(
    spec: Path,
    inputs: Sequence[str],
    out_dir: Path,
    *,
    executor: ExecutorName = "local",
    scheduler: str | None = None,
    workers: int | None = None,
    overrides: Sequence[str] = (),
    max_frames: int | None = None,
    retries: int = 2,
    progress: bool | ProgressCallback = True,
    notify: Callable[[str], None] = _stderr,
) -> BatchSummary:
    """Run ``spec`` once per input path (see :func:`clip_jobs` and :func:`run_jobs`)."""
    jobs = clip_jobs(spec, inputs, out_dir, overrides=overrides, max_frames=max_frames)
    return run_jobs(
        jobs, out_dir, executor=executor, scheduler=scheduler, workers=workers, retries=retries,
        progress=progress, notify=notify,
    )


__all__ = [
    "BatchSummary",
    "ExecutorName",
    "Job",
    "JobResult",
    "clip_jobs",
    "clip_names",
    "job_fingerprint",
    "local_cluster",
    "run_batch",
    "run_job",
    "run_jobs",
]

