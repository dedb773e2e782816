"""Batches: the same recordings whichever executor runs them, faults contained, resume.

Every test here uses the batch test plugin (tests/batch/plugin, see conftest.py); the Dask tests
run LocalClusters bound to 127.0.0.1 that the tests themselves close.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from mcap.reader import make_reader

from workbench.batch import (
    BatchSummary,
    Job,
    JobResult,
    clip_jobs,
    clip_names,
    local_cluster,
    run_batch,
    run_jobs,
)
from workbench.errors import SpecError
from workbench.recording import Recording

pytestmark = pytest.mark.usefixtures("batch_plugin")

SPEC = """\
name: batch-numbers
inputs:
  numbers: a text file, one number per line
nodes:
  - id: read
    plugin: batchtest.numbers
    params: {path: "${input.numbers}"}
  - id: work
    plugin: batchtest.work
    in: {x: read.value}
    params: {iterations: 300}
  - id: crash
    plugin: batchtest.crash_once
    in: {x: work.y}
  - id: total
    plugin: batchtest.total
    in: {x: crash.y}
"""


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    path = tmp_path / "numbers.yaml"
    path.write_text(SPEC)
    return path


def make_clips(folder: Path, count: int, frames: int = 12) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for index in range(count):
        path = folder / f"clip{index}.txt"
        path.write_text("\n".join(str(index * 10 + f * 0.5) for f in range(frames)) + "\n")
        paths.append(str(path))
    return paths


def data_messages(path: Path) -> list[tuple[str, int, int, bytes]]:
    """Every message but the timings, as raw bytes: (topic, log time, sequence, data)."""
    with path.open("rb") as stream:
        return [
            (channel.topic, message.log_time, message.sequence, bytes(message.data))
            for _, channel, message in make_reader(stream).iter_messages(log_time_order=True)
            if not channel.topic.endswith("/_timing")
        ]


def assert_same_recordings(a: BatchSummary, b: BatchSummary) -> None:
    assert [j.name for j in a.jobs] == [j.name for j in b.jobs]
    for left, right in zip(a.jobs, b.jobs, strict=True):
        assert left.recording and right.recording
        messages = data_messages(Path(left.recording))
        assert messages, f"{left.name} recorded nothing"
        assert messages == data_messages(Path(right.recording)), left.name


def statuses(summary: BatchSummary) -> dict[str, str]:
    return {job.name: job.status for job in summary.jobs}


@pytest.fixture(scope="module")
def shared_cluster(batch_plugin: dict[str, str]) -> Iterator[object]:
    """The executor's own 2-worker cluster, which a test can reach as an external scheduler."""
    from distributed import Client

    with local_cluster(2, retries=2) as cluster, Client(cluster) as client:
        yield client


# --- naming and planning -----------------------------------------------------------------------


def test_clip_names_are_stems_made_unique_by_their_folders(tmp_path: Path) -> None:
    assert clip_names(["a/walk.mp4", "b/run.mp4"]) == ["walk", "run"]
    assert clip_names(["x/walk/video.mp4", "x/run/video.mp4", "y/jump.mp4"]) == [
        "walk-video", "run-video", "jump",
    ]
    assert clip_names(["p/q/walk/v.mp4", "r/q/walk/v.mp4"]) == ["p-q-walk-v", "r-q-walk-v"]
    assert clip_names(["odd name!.txt"]) == ["odd_name"]
    with pytest.raises(ValueError, match="more than once"):
        clip_names(["a/walk.mp4", "a/../a/walk.mp4"])


def test_a_broken_spec_fails_before_any_job_runs(tmp_path: Path) -> None:
    broken = tmp_path / "broken.yaml"
    broken.write_text(SPEC.replace("batchtest.total", "batchtest.no_such_node"))
    clips = make_clips(tmp_path / "clips", 2)
    with pytest.raises(SpecError, match="no_such_node"):
        run_batch(broken, clips, tmp_path / "out", progress=False)
    assert not (tmp_path / "out" / "summary.json").exists()


# --- the executor's own cluster ------------------------------------------------------------------


def test_the_batch_cluster_leaves_the_cores_to_the_jobs(shared_cluster: object) -> None:
    """None of its servers samples stacks or ticks every 20 ms (see QUIET_CLUSTER_CONFIG)."""

    def worker_timers(dask_worker: object) -> tuple[bool, float, float]:
        return (
            "profile" in dask_worker.periodic_callbacks,  # type: ignore[attr-defined]
            dask_worker._tick_interval,  # type: ignore[attr-defined]
            dask_worker.memory_manager.memory_monitor_interval,  # type: ignore[attr-defined]
        )

    def scheduler_settings(dask_scheduler: object) -> tuple[int, float]:
        return dask_scheduler.allowed_failures, dask_scheduler._tick_interval  # type: ignore[attr-defined]

    client = shared_cluster
    timers = client.run(worker_timers)  # type: ignore[attr-defined]
    assert len(timers) == 2
    assert set(timers.values()) == {(False, 1.0, 0.5)}
    assert client.run_on_scheduler(scheduler_settings) == (2, 1.0)  # type: ignore[attr-defined]
    nannies = client.cluster.workers.values()  # type: ignore[attr-defined]
    assert {nanny.memory_manager.memory_monitor_interval for nanny in nannies} == {0.5}


# --- the same bytes whichever executor -------------------------------------------------------


def test_dask_and_process_pool_record_what_local_records(spec: Path, tmp_path: Path) -> None:
    clips = make_clips(tmp_path / "clips", 4)
    local = run_batch(spec, clips, tmp_path / "local", executor="local", progress=False)
    notices: list[str] = []
    on_dask = run_batch(
        spec, clips, tmp_path / "dask", executor="dask", workers=2, progress=False,
        notify=notices.append,
    )
    pooled = run_batch(spec, clips, tmp_path / "pool", executor="process", workers=2, progress=False)
    for summary in (local, on_dask, pooled):
        assert summary.counts()["ok"] == 4, summary.to_json()
        assert summary.exit_code == 0
    assert_same_recordings(local, on_dask)
    assert_same_recordings(local, pooled)
    # The work really left this process, and was spread over both Dask workers.
    assert {j.worker for j in on_dask.jobs}.isdisjoint({j.worker for j in local.jobs})
    assert len({j.worker for j in on_dask.jobs}) == 2
    assert all(j.frames == 12 and j.fps for j in on_dask.jobs)
    # Without bokeh there is no dashboard to announce; with it, its loopback address.
    assert all(n.startswith("Dask dashboard: http://127.0.0.1:") for n in notices)
    assert on_dask.dashboard is None or on_dask.dashboard.startswith("http://127.0.0.1:")


# --- faults ------------------------------------------------------------------------------------


def test_a_corrupt_input_and_a_failing_node_are_reported_and_the_rest_finish(
    spec: Path, tmp_path: Path, shared_cluster: object
) -> None:
    clips = make_clips(tmp_path / "clips", 4)
    Path(clips[1]).write_text("1.0\nnot a number\n")
    Path(clips[2]).write_text("1.0\n2.0\n-3.0\n4.0\n")
    address = shared_cluster.scheduler.address  # type: ignore[attr-defined]
    summary = run_batch(spec, clips, tmp_path / "out", executor="dask", scheduler=address, progress=False)
    assert statuses(summary) == {"clip0": "ok", "clip1": "failed", "clip2": "failed", "clip3": "ok"}
    corrupt, raising = summary.job("clip1"), summary.job("clip2")
    assert corrupt.error_type == "InputError" and corrupt.exit_code == 2
    assert "line 2 is not a number" in (corrupt.error or "")
    assert raising.error_type == "NodeFailure" and raising.exit_code == 1
    assert "node 'work'" in (raising.error or "") and "frame 2" in (raising.error or "")
    assert summary.exit_code == 2
    row = next(line for line in summary.table().splitlines() if line.startswith("clip1 "))
    assert row.split()[1] == "failed" and row.endswith("line 2 is not a number")
    written = json.loads((tmp_path / "out" / "summary.json").read_text())
    by_name = {job["name"]: job for job in written["jobs"]}
    assert by_name["clip1"]["input"] == str(Path(clips[1]).resolve())
    assert by_name["clip1"]["status"] == "failed" and "not a number" in by_name["clip1"]["error"]
    assert written["counts"] == {"ok": 2, "failed": 2, "skipped": 0, "pending": 0}
    # A failed run never leaves a recording under the final name; the partial one is kept to look at.
    assert not (tmp_path / "out" / "clip2.mcap").exists()
    assert raising.recording == str(tmp_path / "out" / "clip2.partial.mcap")
    assert Recording(Path(raising.recording)).counts()["/work/y"] == 2


def _crash_one_clip(clips: list[str], crashing: int) -> list[str]:
    """Markers for every clip but ``crashing``: that one's worker exits once, mid-run."""
    for index, clip in enumerate(clips):
        if index != crashing:
            Path(f"{clip}.ok").write_text("")
    return ["crash.marker=${input.numbers}.ok"]


def test_a_dask_worker_that_dies_mid_job_has_its_job_rerun(
    spec: Path, tmp_path: Path, shared_cluster: object
) -> None:
    clips = make_clips(tmp_path / "clips", 4, frames=30)
    overrides = _crash_one_clip(clips, crashing=2)
    client = shared_cluster
    before = set(client.run(os.getpid).values())  # type: ignore[attr-defined]
    address = client.scheduler.address  # type: ignore[attr-defined]
    summary = run_batch(
        spec, clips, tmp_path / "dask", executor="dask", scheduler=address,
        overrides=overrides, progress=False,
    )
    assert summary.counts()["ok"] == 4, summary.to_json()
    died = int(Path(f"{clips[2]}.ok").read_text())
    assert died in before
    assert summary.job("clip2").worker is not None
    assert not summary.job("clip2").worker.endswith(f":{died}")
    # The rerun on a fresh worker recorded exactly what an undisturbed run records.
    undisturbed = run_batch(spec, clips, tmp_path / "local", overrides=overrides, progress=False)
    assert_same_recordings(summary, undisturbed)


def test_a_process_pool_worker_that_dies_has_its_job_rerun(spec: Path, tmp_path: Path) -> None:
    clips = make_clips(tmp_path / "clips", 3)
    overrides = _crash_one_clip(clips, crashing=0)
    summary = run_batch(
        spec, clips, tmp_path / "out", executor="process", workers=2, overrides=overrides,
        progress=False,
    )
    assert summary.counts()["ok"] == 3, summary.to_json()
    assert Path(f"{clips[0]}.ok").exists()


def test_a_job_that_keeps_killing_its_worker_fails_alone(spec: Path, tmp_path: Path) -> None:
    clips = make_clips(tmp_path / "clips", 2)
    Path(f"{clips[1]}.ok").write_text("")
    # No retries: clip0's one crash is final; clip1, queued behind it, must not pay for it.
    jobs = clip_jobs(spec, clips, tmp_path / "out", overrides=["crash.marker=${input.numbers}.ok"])
    summary = run_jobs(jobs, tmp_path / "out", executor="process", workers=1, retries=0, progress=False)
    assert statuses(summary) == {"clip0": "failed", "clip1": "ok"}
    crashed = summary.job("clip0")
    assert crashed.error_type == "BrokenProcessPool" and crashed.exit_code == 1
    assert "crashed" in (crashed.error or "")


# --- resume ------------------------------------------------------------------------------------


def test_a_rerun_skips_complete_recordings_and_redoes_the_rest(spec: Path, tmp_path: Path) -> None:
    clips = make_clips(tmp_path / "clips", 4)
    out = tmp_path / "out"
    first = run_batch(spec, clips, out, progress=False)
    assert first.counts()["ok"] == 4
    stamps = {job.name: Path(job.recording or "").stat().st_mtime_ns for job in first.jobs}
    # clip1 was being written when its run was killed: only its first half reached the disk.
    killed = out / "clip1.mcap"
    killed.write_bytes(killed.read_bytes()[: killed.stat().st_size // 2])
    assert not Recording(killed).complete
    # clip3's input changed since its recording was made.
    Path(clips[3]).write_text("7\n8\n9\n")

    ran: list[str] = []
    again = run_batch(spec, clips, out, progress=lambda result: ran.append(result.name))
    assert sorted(ran) == ["clip1", "clip3"]
    assert statuses(again) == {"clip0": "skipped", "clip1": "ok", "clip2": "skipped", "clip3": "ok"}
    assert again.job("clip0").frames == 12 and again.job("clip3").frames == 3
    for name in ("clip0", "clip2"):
        assert (out / f"{name}.mcap").stat().st_mtime_ns == stamps[name]
    assert Recording(killed).complete
    assert data_messages(killed) == data_messages(Path(first.job("clip1").recording or ""))

    # Other params make other recordings: nothing is skipped.
    changed = run_batch(spec, clips, out, overrides=["work.iterations=10"], progress=False)
    assert changed.counts()["ok"] == 4


def test_the_summary_is_written_as_jobs_finish_and_survives_an_interrupt(
    spec: Path, tmp_path: Path
) -> None:
    clips = make_clips(tmp_path / "clips", 3)
    out = tmp_path / "out"
    seen: list[dict[str, str]] = []

    def stop_after_two(result: JobResult) -> None:
        written = json.loads((out / "summary.json").read_text())
        seen.append({job["name"]: job["status"] for job in written["jobs"]})
        if len(seen) == 2:
            raise KeyboardInterrupt

    summary = run_batch(spec, clips, out, progress=stop_after_two)
    assert seen == [
        {"clip0": "ok", "clip1": "pending", "clip2": "pending"},
        {"clip0": "ok", "clip1": "ok", "clip2": "pending"},
    ]
    assert summary.interrupted and statuses(summary)["clip2"] == "pending"
    written = json.loads((out / "summary.json").read_text())
    assert written["interrupted"] is True
    assert written["counts"] == {"ok": 2, "failed": 0, "skipped": 0, "pending": 1}
    # The rerun finishes the job the interrupt left and nothing else.
    ran: list[str] = []
    run_batch(spec, clips, out, progress=lambda result: ran.append(result.name))
    assert ran == ["clip2"]


def test_jobs_of_variants_share_a_batch(spec: Path, tmp_path: Path) -> None:
    """Sweep points (or A/B variants) are jobs like clips: one recording each."""
    (clip,) = make_clips(tmp_path / "clips", 1)
    out = tmp_path / "sweep"
    jobs = [
        Job(f"iterations-{n}", spec, (clip,), out / f"iterations-{n}.mcap", (f"work.iterations={n}",))
        for n in (1, 2, 3)
    ]
    summary = run_jobs(jobs, out, progress=False)
    assert summary.counts()["ok"] == 3
    finals = [data_messages(Path(job.recording or ""))[-1] for job in summary.jobs]
    assert len(set(finals)) == 3
    with pytest.raises(ValueError, match="share the name"):
        run_jobs([jobs[0], jobs[0]], out, progress=False)
