"""Recordings: exact round trips, crash recovery, unreadable inputs and ``describe``."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from mcap.writer import Writer
from pydantic import BaseModel

from workbench import foxglove as fx
from workbench.errors import InputError
from workbench.messages import ArrayOf, Message, Timing
from workbench.recording import RecordedMessage, Recorder, Recording, describe

ROOT = Path(__file__).resolve().parents[2]


class Joint(BaseModel):
    name: str
    confidence: float
    visible: bool


class Pose2D(Message):
    type_name: ClassVar[str] = "test.Pose2D"
    xy: ArrayOf("float32", shape="J×2")  # type: ignore[valid-type]
    ids: ArrayOf("int64")  # type: ignore[valid-type]
    joints: list[Joint] = []
    blob: bytes = b""
    note: str = ""


TYPES: dict[str, type[Message]] = {
    Pose2D.type_name: Pose2D, Timing.type_name: Timing, fx.CompressedImage.type_name: fx.CompressedImage,
}


def pose(frame: int) -> Pose2D:
    return Pose2D(
        frame=frame,
        xy=np.array([[frame, 0.5], [1.25, -frame]], dtype=np.float32),
        ids=np.array([frame, 2**40], dtype=np.int64),
        joints=[Joint(name="wrist_l", confidence=0.25 * frame, visible=frame % 2 == 0)],
        blob=bytes([frame % 256, 0xFF, 0xFB]),
        note=f"frame {frame} — ünïcode",
    )


def write_poses(path: Path, frames: int, **recorder_options: object) -> list[Pose2D]:
    written = [pose(i) for i in range(frames)]
    with Recorder(path, **recorder_options) as recorder:  # type: ignore[arg-type]
        for message in written:
            recorder.write("/pose/out", message, 1_000 + message.frame * 40_000_000)
    return written


def test_round_trip_is_exact(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    written = write_poses(path, 20)
    with Recording(path, TYPES) as recording:
        assert recording.complete and recording.indexed and recording.recovered_messages == 0
        read = list(recording.messages())
    assert [topic for topic, _, _ in read] == ["/pose/out"] * 20
    assert [t for _, t, _ in read] == [1_000 + i * 40_000_000 for i in range(20)]
    for (_, _, message), original in zip(read, written, strict=True):
        assert isinstance(message, Pose2D)
        assert message == original
        assert message.xy.dtype == np.float32 and np.array_equal(message.xy, original.xy)
        assert message.ids.dtype == np.int64 and message.ids[1] == 2**40
        assert message.blob == original.blob and message.joints == original.joints


def test_messages_come_in_log_time_order_across_chunks_and_topics(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with Recorder(path, chunk_size=200) as recorder:  # many chunks, written out of time order
        for frame in reversed(range(30)):
            recorder.write("/pose/out", pose(frame), frame * 10)
            recorder.write("/pose/_timing", Timing(frame=frame, node="pose", seconds=0.1), frame * 10)
    with Recording(path, TYPES) as recording:
        times = [t for _, t, _ in recording.messages()]
        assert times == sorted(times) and len(times) == 60
        timing = list(recording.messages(["/pose/_timing"]))
        assert [m.frame for _, _, m in timing] == list(range(30))
        assert all(isinstance(m, Timing) for _, _, m in timing)
        assert recording.counts() == {"/pose/out": 30, "/pose/_timing": 30}


def test_channels_schemas_attachments_metadata(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    spec = b"nodes:\n  pose: {type: detector}\n"
    versions = json.dumps({"motion-workbench": "0.1.0"})
    with Recorder(path, attachments={"pipeline.yaml": spec},
                  metadata={"workbench": {"spec": spec.decode(), "versions": versions}}) as recorder:
        recorder.write("/pose/out", pose(0), 5)
        recorder.write("/video/frame", fx.CompressedImage(
            frame=0, timestamp=fx.Time.from_ns(5), data=b"\xff\xd8", format="jpeg"), 5)
    with Recording(path, TYPES) as recording:
        assert recording.topics() == {"/pose/out": "test.Pose2D",
                                      "/video/frame": "foxglove.CompressedImage"}
        assert recording.attachments == {"pipeline.yaml": spec}
        assert recording.metadata == {"workbench": {"spec": spec.decode(), "versions": versions}}
    # The channel's schema is the record type's own JSON Schema, under its stable name.
    from mcap.reader import make_reader

    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    schemas = {s.name: s for s in summary.schemas.values()}
    assert schemas["foxglove.CompressedImage"].encoding == "jsonschema"
    assert json.loads(schemas["test.Pose2D"].data) == Pose2D.json_schema()
    assert {c.message_encoding for c in summary.channels.values()} == {"json"}


def test_record_type_conversion_is_applied(tmp_path: Path) -> None:
    class Gray(Message):
        type_name: ClassVar[str] = "test.Gray"
        pixels: bytes

        @classmethod
        def record_type(cls) -> type[Message]:
            return fx.CompressedImage

        def to_record(self, time_ns: int) -> Message:
            return fx.CompressedImage(frame=self.frame, timestamp=fx.Time.from_ns(time_ns),
                                      data=self.pixels, format="png")

    path = tmp_path / "run.mcap"
    with Recorder(path) as recorder:
        recorder.write("/mask/out", Gray(frame=4, pixels=b"\x89PNG"), 2_500_000_000)
    with Recording(path) as recording:
        [(topic, _, record)] = list(recording.messages())
        assert recording.topics() == {"/mask/out": "foxglove.CompressedImage"}
    assert isinstance(record, fx.CompressedImage)
    assert record.frame == 4 and record.data == b"\x89PNG" and record.timestamp == fx.Time(sec=2, nsec=500_000_000)


def test_a_topic_keeps_its_type(tmp_path: Path) -> None:
    with Recorder(tmp_path / "run.mcap") as recorder:
        recorder.write("/x", pose(0), 0)
        with pytest.raises(TypeError, match="/x records test.Pose2D"):
            recorder.write("/x", Timing(node="x", seconds=1.0), 1)
        with pytest.raises(ValueError, match="non-negative"):
            recorder.write("/x", pose(1), -5)


def test_unknown_schema_decodes_to_a_recorded_message(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_poses(path, 2)
    with Recording(path, types={}) as recording:
        [(_, _, first), _] = list(recording.messages())
    assert isinstance(first, RecordedMessage)
    assert type(first).type_name == "test.Pose2D"
    assert first.frame == 0
    assert first.model_extra is not None and first.model_extra["xy"] == [[0.0, 0.5], [1.25, 0.0]]


def test_frame_comes_from_the_sequence_when_json_lacks_it(tmp_path: Path) -> None:
    # A file as another tool writes it: Foxglove's own fields only, the frame in `sequence`.
    path = tmp_path / "foreign.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema_id = writer.register_schema("foxglove.CompressedImage", "jsonschema", b"{}")
        channel_id = writer.register_channel("/camera", "json", schema_id)
        data = {"timestamp": {"sec": 1, "nsec": 0}, "frame_id": "cam", "data": "/w==", "format": "png"}
        writer.add_message(channel_id, 10, json.dumps(data).encode(), 10, sequence=9)
        writer.finish()
    with Recording(path) as recording:
        [(_, _, image)] = list(recording.messages())
    assert isinstance(image, fx.CompressedImage) and image.frame == 9 and image.data == b"\xff"


# --- crash safety ---------------------------------------------------------------------------------


def test_snapshot_before_close_is_readable_up_to_the_last_flush(tmp_path: Path) -> None:
    path, snapshot = tmp_path / "run.mcap", tmp_path / "killed.mcap"
    recorder = Recorder(path, attachments={"pipeline.yaml": b"spec"},
                        metadata={"workbench": {"spec": "spec"}}, flush_seconds=3600)
    for frame in range(10):
        recorder.write("/pose/out", pose(frame), frame)
    recorder.flush()
    for frame in range(10, 15):  # still in the open chunk: lost by a kill
        recorder.write("/pose/out", pose(frame), frame)
    snapshot.write_bytes(path.read_bytes())
    recorder.close()

    with Recording(snapshot, TYPES) as recording:
        assert not recording.complete and not recording.indexed
        assert recording.recovered_messages == 10
        assert recording.counts() == {"/pose/out": 10}
        assert [m for _, _, m in recording.messages()] == [pose(i) for i in range(10)]
        assert recording.attachments == {"pipeline.yaml": b"spec"}
        assert recording.metadata == {"workbench": {"spec": "spec"}}
    with Recording(path, TYPES) as finished:
        assert finished.complete and finished.counts() == {"/pose/out": 15}


def test_every_truncation_reads_a_prefix(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    written = write_poses(path, 40, chunk_size=600)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    recovered_counts = []
    for length in range(0, len(data), 97):
        cut.write_bytes(data[:length])
        try:
            recording = Recording(cut, TYPES)
        except InputError as error:
            assert str(cut) in str(error)
            assert length < 100  # only a file cut inside its header is unreadable
            continue
        with recording:
            read = [m for _, _, m in recording.messages()]
            assert read == written[: len(read)]
            assert recording.recovered_messages == len(read) or recording.complete
            recovered_counts.append(len(read))
    assert recovered_counts == sorted(recovered_counts)
    assert 0 < recovered_counts[len(recovered_counts) // 2] < 40


def test_a_full_chunk_reaches_the_file_without_waiting_for_the_timer(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    recorder = Recorder(path, chunk_size=500, flush_seconds=3600)
    for frame in range(20):
        recorder.write("/pose/out", pose(frame), frame)
    snapshot = tmp_path / "snapshot.mcap"
    snapshot.write_bytes(path.read_bytes())
    recorder.close()
    with Recording(snapshot, TYPES) as recording:
        assert 10 <= recording.recovered_messages < 20


def test_flush_falls_back_to_the_private_chunk_end(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # mcap releases before Writer.flush() only have the name-mangled __finalize_chunk.
    monkeypatch.delattr(Writer, "flush")
    path = tmp_path / "run.mcap"
    recorder = Recorder(path, flush_seconds=3600)
    for frame in range(3):
        recorder.write("/pose/out", pose(frame), frame)
    recorder.flush()
    snapshot = tmp_path / "snapshot.mcap"
    snapshot.write_bytes(path.read_bytes())
    recorder.close()
    with Recording(snapshot, TYPES) as recording:
        assert recording.recovered_messages == 3


KILLED_WRITER = textwrap.dedent(
    """
    import sys, time
    from workbench.messages import Timing
    from workbench.recording import Recorder
    recorder = Recorder(sys.argv[1], attachments={"pipeline.yaml": b"spec"}, flush_seconds=0.2)
    print("ready", flush=True)
    frame = 0
    while True:
        recorder.write("/clock/_timing", Timing(frame=frame, node="clock", seconds=0.001),
                       time.time_ns())
        frame += 1
        time.sleep(0.002)
    """
)


def test_sigkilled_writer_loses_at_most_the_flush_interval(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path)],
                             stdout=subprocess.PIPE, env=env)
    assert child.stdout is not None and child.stdout.readline().strip() == b"ready"
    time.sleep(1.3)
    killed_at_ns = time.time_ns()
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=10)

    with Recording(path) as recording:
        assert not recording.complete
        frames = [m.frame for _, _, m in recording.messages()]
        last_ns = max(t for _, t, _ in recording.messages())
        assert recording.attachments == {"pipeline.yaml": b"spec"}
    assert recording.recovered_messages == len(frames) > 100
    assert frames == list(range(len(frames)))  # a gapless prefix
    lost_seconds = (killed_at_ns - last_ns) / 1e9
    assert lost_seconds < 0.2 + 0.25, f"lost {lost_seconds:.2f} s of messages"


# --- unreadable inputs ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "content, reason",
    [
        (None, "No such file"),
        (b"", "empty"),
        (bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8)), "not an MCAP"),
        (b"\x89MCAP0\r\n", "cut short"),
        (b"\x89MCAP0\r\n" + b"\x07" * 64, "not an MCAP"),
    ],
    ids=["missing", "empty", "random", "magic-only", "no-header"],
)
def test_unreadable_files_raise_input_error_naming_the_path(
    tmp_path: Path, content: bytes | None, reason: str
) -> None:
    path = tmp_path / "bad.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=reason) as raised:
        Recording(path)
    assert str(path) in str(raised.value)
    assert raised.value.exit_code == 2


def test_describe(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with Recorder(path, attachments={"pipeline.yaml": b"nodes: {}"},
                  metadata={"workbench": {"spec": "nodes: {}"}}) as recorder:
        for frame in range(26):  # 25 fps for one second
            recorder.write("/pose/out", pose(frame), frame * 40_000_000)
            if frame % 5 == 0:
                recorder.write("/pose/_timing", Timing(frame=frame, node="pose", seconds=0.01),
                               frame * 40_000_000)
    info = describe(path)
    assert json.loads(json.dumps(info)) == info  # JSON-ready
    assert info["complete"] is True and info["recovered_messages"] == 0
    assert info["size_bytes"] == path.stat().st_size
    assert info["message_count"] == 32
    assert info["start_ns"] == 0 and info["end_ns"] == 1_000_000_000 and info["duration_s"] == 1.0
    assert info["library"].startswith("motion-workbench/")
    pose_channel, timing_channel = info["channels"]
    assert pose_channel == {
        "topic": "/pose/out", "schema": "test.Pose2D", "message_encoding": "json",
        "message_count": 26, "first_log_time_ns": 0, "last_log_time_ns": 1_000_000_000,
        "frequency_hz": pytest.approx(25.0),
    }
    assert timing_channel["message_count"] == 6 and timing_channel["frequency_hz"] == pytest.approx(5.0)
    assert info["attachments"] == [
        {"name": "pipeline.yaml", "media_type": "application/yaml", "size_bytes": 9}
    ]
    assert info["metadata"] == {"workbench": {"spec": "nodes: {}"}}

    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-200])
    cut_info = describe(cut)
    assert cut_info["complete"] is False
    assert cut_info["message_count"] == cut_info["recovered_messages"] == 32
    assert cut_info["truncated_bytes"] > 0
    assert cut_info["channels"][0]["message_count"] == 26


# --- property: any messages survive a recording exactly ------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False, width=32)
messages = st.builds(
    Pose2D,
    frame=st.integers(0, 2**32 - 1),
    xy=hnp.arrays(np.float32, hnp.array_shapes(min_dims=1, max_dims=2, max_side=5), elements=finite),
    ids=hnp.arrays(np.int64, st.integers(0, 6)),
    joints=st.lists(st.builds(Joint, name=st.text(max_size=8), confidence=finite, visible=st.booleans()),
                    max_size=3),
    blob=st.binary(max_size=64),
    note=st.text(max_size=20),
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batch=st.lists(st.tuples(st.sampled_from(["/a/out", "/b/out"]), messages,
                                st.integers(0, 2**63)), min_size=1, max_size=8))
def test_property_round_trip_is_exact(batch: list[tuple[str, Pose2D, int]]) -> None:
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "run.mcap"
        with Recorder(path, chunk_size=256) as recorder:
            for topic, message, time_ns in batch:
                recorder.write(topic, message, time_ns)
        with Recording(path, TYPES) as recording:
            read = list(recording.messages())
    expected = sorted(batch, key=lambda item: item[2])  # stable: file order among equal times
    assert [(topic, t) for topic, t, _ in read] == [(topic, t) for topic, _, t in expected]
    for (_, _, got), (_, want, _) in zip(read, expected, strict=True):
        assert got == want
        assert isinstance(got, Pose2D) and got.xy.shape == want.xy.shape
