"""Recordings: every intermediate of a run, written to and read back from MCAP.

A recording has one channel per topic (``/<node_id>/<port>``), JSON messages under a JSON Schema,
``log_time`` = the frame's timestamp in ns and ``sequence`` = the frame index. The resolved spec and
package versions go in at open time (attachments and metadata records), so a run that is killed
still says what produced it.

Crash safety: the :class:`Recorder` ends the open chunk and flushes the file whenever
``flush_seconds`` have passed since the last flush, and flushes the file whenever a chunk fills
``chunk_size``. A SIGKILL therefore loses at most the messages of the last ``flush_seconds``.
:class:`Recording` reads a file without a summary (the writer never reached ``close()``) by scanning
it up to the last complete record, tolerating the truncated tail.
"""

from __future__ import annotations

import heapq
import io
import json
import mimetypes
import struct
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import cache, cached_property, lru_cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO, ClassVar

import pydantic
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Chunk, Header, MessageIndex, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import breakup_chunk
from mcap.summary import Summary
from mcap.writer import CompressionType, Writer
from pydantic import ConfigDict

from workbench import foxglove
from workbench.errors import InputError, WorkbenchError
from workbench.messages import Message, Timing

MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes that open and close every MCAP file."""

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
DEFAULT_CHUNK_SIZE = 1024 * 1024

_RECORD_HEADER = struct.Struct("<BQ")  # opcode, length of the record's content
_FOOTER_LENGTH = 8 + 8 + 4  # summary_start, summary_offset_start, summary_crc
_MAX_SEQUENCE = 2**32 - 1  # MCAP's sequence field is a uint32
_MAX_TIME_NS = 2**64 - 1  # log and publish times are uint64

# What mcap's readers and the decompressors raise on damaged or truncated bytes.
_DAMAGE = (McapError, struct.error, ValueError, EOFError, RuntimeError, zstandard.ZstdError)

_MEDIA_TYPES = {".yaml": "application/yaml", ".yml": "application/yaml", ".json": "application/json"}


@lru_cache(maxsize=1)
def _library_name() -> str:
    try:
        ours = version("motion-workbench")
    except PackageNotFoundError:
        ours = "unknown"
    try:
        theirs = version("mcap")
    except PackageNotFoundError:
        theirs = "unknown"
    return f"motion-workbench/{ours} mcap-python/{theirs}"


@cache
def _schema_data(record_type: type[Message]) -> bytes:
    """The compact JSON Schema of a record type; generating it is slow, and it never changes."""
    return json.dumps(record_type.json_schema(), separators=(",", ":")).encode()


def _media_type(name: str) -> str:
    suffix = Path(name).suffix.lower()
    return _MEDIA_TYPES.get(suffix) or mimetypes.guess_type(name)[0] or "application/octet-stream"


def _end_chunk(writer: Writer, stream: BinaryIO) -> None:
    """Write the chunk in progress (if it holds a message) and flush ``stream``.

    This is the one place that reaches into the writer: ``Writer.flush()`` is public in recent
    mcap releases; older ones only have the name-mangled ``__finalize_chunk``.
    """
    if hasattr(writer, "flush"):
        writer.flush()  # type: ignore[no-untyped-call]
    else:
        writer._Writer__finalize_chunk()  # type: ignore[attr-defined]
    stream.flush()


class Recorder:
    """Writes messages to an MCAP file; use as a context manager so the summary gets written.

    Parameters
    ----------
    path:
        The file to create (overwritten if it exists).
    attachments:
        Files to embed, name → content (e.g. ``{"pipeline.yaml": spec_bytes}``); written at open.
    metadata:
        Metadata records, name → string map (e.g. ``{"workbench": {"spec": ..., "versions": ...}}``);
        written at open.
    chunk_size:
        Uncompressed bytes after which a chunk is compressed (zstd) and written.
    flush_seconds:
        The longest time a written message may stay in memory: bounds what a SIGKILL loses.

    Examples
    --------
    >>> from workbench.messages import Timing
    >>> with Recorder("run.mcap", attachments={"pipeline.yaml": b"nodes: []"}) as recorder:
    ...     recorder.write("/clock/_timing", Timing(frame=0, node="clock", seconds=0.1), 0)
    """

    def __init__(
        self,
        path: str | Path,
        *,
        attachments: Mapping[str, bytes] | None = None,
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_seconds: float = 1.0,
    ) -> None:
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        if flush_seconds < 0:
            raise ValueError(f"flush_seconds must not be negative, got {flush_seconds}")
        self.path = Path(path)
        try:
            self._stream: BinaryIO = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as error:
            raise WorkbenchError(f"cannot write recording {self.path}: {error.strerror}") from error
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._flush_seconds = flush_seconds
        # topic → (channel id, the record type its schema describes)
        self._channels: dict[str, tuple[int, type[Message]]] = {}
        self._schema_ids: dict[str, int] = {}
        self._closed = False
        self.message_count = 0

        self._writer.start(profile="", library=_library_name())
        now_ns = time.time_ns()
        for name, data in (attachments or {}).items():
            self._writer.add_attachment(
                create_time=now_ns, log_time=now_ns, name=name, media_type=_media_type(name),
                data=bytes(data),
            )
        for name, values in (metadata or {}).items():
            self._writer.add_metadata(name, dict(values))
        self._stream.flush()
        self._last_flush = time.monotonic()
        self._stream_position = self._stream.tell()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def write(self, topic: str, message: Message, time_ns: int) -> None:
        """Record ``message`` on ``topic`` at ``time_ns`` (the frame's timestamp, ns).

        The message is converted with :meth:`Message.to_record`; the first message on a topic
        creates its channel, and every later one must have the same record type.
        """
        if self._closed:
            raise ValueError(f"recording {self.path} is closed")
        if not 0 <= time_ns <= _MAX_TIME_NS:
            raise ValueError(f"time_ns must be a non-negative 64-bit integer, got {time_ns}")
        record = message.to_record(time_ns)
        if not 0 <= record.frame <= _MAX_SEQUENCE:
            raise ValueError(f"frame must fit an unsigned 32-bit integer, got {record.frame}")
        known = self._channels.get(topic)
        if known is None:
            known = self._open_channel(topic, type(record))
        channel_id, record_type = known
        if type(record) is not record_type:
            raise TypeError(
                f"topic {topic} records {record_type.type_name}, not {type(record).type_name}"
            )
        # The serializer's bytes directly: Message.encode() would round-trip through str.
        data = record.__pydantic_serializer__.to_json(record)
        self._writer.add_message(
            channel_id=channel_id, log_time=time_ns, data=data, publish_time=time_ns,
            sequence=record.frame,
        )
        self.message_count += 1
        self._flush_if_due()

    def flush(self) -> None:
        """Write the chunk in progress and flush the file: everything so far survives a crash."""
        _end_chunk(self._writer, self._stream)
        self._last_flush = time.monotonic()
        self._stream_position = self._stream.tell()

    def close(self) -> None:
        """Write the last chunk, the summary and the footer, and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()  # type: ignore[no-untyped-call]
        finally:
            self._stream.close()

    def _open_channel(self, topic: str, record_type: type[Message]) -> tuple[int, type[Message]]:
        schema_id = self._schema_ids.get(record_type.type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name=record_type.type_name, encoding=SCHEMA_ENCODING, data=_schema_data(record_type)
            )
            self._schema_ids[record_type.type_name] = schema_id
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id
        )
        self._channels[topic] = (channel_id, record_type)
        return channel_id, record_type

    def _flush_if_due(self) -> None:
        if time.monotonic() - self._last_flush >= self._flush_seconds:
            self.flush()
            return
        # The writer has just written a full chunk into the file's buffer: push it to the OS.
        position = self._stream.tell()
        if position != self._stream_position:
            self._stream.flush()
            self._stream_position = position


# --- reading --------------------------------------------------------------------------------------


class RecordedMessage(Message):
    """A message whose schema name the reader does not know: its JSON fields, as they were.

    Each unknown schema name gets its own subclass (so ``type_name`` is the recorded schema
    name); the fields are attributes and ``model_extra``, ndarrays come back as lists and bytes
    as base64 strings.
    """

    model_config = ConfigDict(extra="allow")
    type_name: ClassVar[str] = "workbench.RecordedMessage"


@dataclass(frozen=True)
class ChannelInfo:
    """What a recording holds on one topic."""

    topic: str
    schema_name: str
    message_encoding: str
    message_count: int
    first_log_time_ns: int | None
    last_log_time_ns: int | None

    @property
    def frequency_hz(self) -> float | None:
        """Mean message rate over the channel's time span; ``None`` below two distinct times."""
        if self.first_log_time_ns is None or self.last_log_time_ns is None:
            return None
        span_ns = self.last_log_time_ns - self.first_log_time_ns
        if self.message_count < 2 or span_ns <= 0:
            return None
        return (self.message_count - 1) * 1e9 / span_ns


@dataclass(frozen=True)
class AttachmentInfo:
    """One attachment's name, media type and size (without reading its data)."""

    name: str
    media_type: str
    size_bytes: int


@dataclass(frozen=True)
class _ChunkRef:
    """Where a chunk is, the time span of its messages and, when indexed, its channels."""

    offset: int
    start_ns: int
    end_ns: int
    channel_ids: frozenset[int] | None


@dataclass
class _TimeSpan:
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None

    def add(self, time_ns: int, count: int = 1) -> None:
        self.count += count
        self.first_ns = time_ns if self.first_ns is None else min(self.first_ns, time_ns)
        self.last_ns = time_ns if self.last_ns is None else max(self.last_ns, time_ns)


@dataclass
class _Scan:
    """What a linear scan of a recording found, up to its last complete record."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    spans: dict[int, _TimeSpan] = field(default_factory=dict)
    chunks: list[_ChunkRef] = field(default_factory=list)
    loose_messages: list[tuple[int, McapMessage]] = field(default_factory=list)
    attachments: dict[str, Attachment] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    end_offset: int = len(MAGIC)


def default_types() -> dict[str, type[Message]]:
    """The engine's own message types by schema name: ``workbench.Timing`` and ``foxglove.*``."""
    engine_types: list[type[Message]] = [
        Timing,
        foxglove.CompressedImage,
        foxglove.ImageAnnotations,
        foxglove.SceneUpdate,
        foxglove.FrameTransform,
    ]
    return {t.type_name: t for t in engine_types}


class Recording:
    """A recording opened for reading, complete or cut short by a crash.

    Parameters
    ----------
    path:
        The MCAP file.
    types:
        Message classes by schema name (``type_name``), used to decode each channel. ``None``
        means :func:`default_types`. A schema name not in it decodes to a
        :class:`RecordedMessage` subclass named after the schema.

    Raises
    ------
    InputError
        The file is missing, unreadable, empty or not MCAP.

    Attributes
    ----------
    complete:
        Whether the writer finished (the file ends with its footer and closing magic).
    recovered_messages:
        For an incomplete recording, how many messages the scan recovered; 0 when complete.
    truncated_bytes:
        Bytes after the last complete record, which the reader ignored (0 when complete).
    indexed:
        Whether the file's summary indexes its chunks, so nothing had to be scanned at open.
    """

    def __init__(self, path: str | Path, types: Mapping[str, type[Message]] | None = None) -> None:
        self.path = Path(path)
        self._types = dict(default_types() if types is None else types)
        self._decoders: dict[int, type[Message]] = {}
        try:
            self._stream: BinaryIO = open(self.path, "rb")  # noqa: SIM115 - closed in close()
            self.size_bytes = self.path.stat().st_size
        except OSError as error:
            raise InputError(f"cannot read recording {self.path}: {error.strerror}") from error
        try:
            self._open()
        except BaseException:
            self._stream.close()
            raise

    def __enter__(self) -> Recording:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the file; the recording cannot be read afterwards."""
        self._stream.close()

    # --- what is in it ---------------------------------------------------------------------------

    def topics(self) -> dict[str, str]:
        """Topic → schema name, in channel order."""
        return {info.topic: info.schema_name for info in self.channels()}

    def counts(self) -> dict[str, int]:
        """Topic → number of messages."""
        return {info.topic: info.message_count for info in self.channels()}

    def channels(self) -> list[ChannelInfo]:
        """Every topic with its schema, message count and first/last log time, in channel order."""
        return list(self._channel_infos.values())

    @cached_property
    def attachments(self) -> dict[str, bytes]:
        """Attachment name → content (e.g. ``pipeline.yaml``)."""
        return {attachment.name: attachment.data for attachment in self._attachment_records()}

    @cached_property
    def attachment_infos(self) -> list[AttachmentInfo]:
        """Name, media type and size of every attachment, without reading the data."""
        if self._summary is not None and self._summary.attachment_indexes:
            return [
                AttachmentInfo(index.name, index.media_type, index.data_size)
                for index in self._summary.attachment_indexes
            ]
        return [
            AttachmentInfo(a.name, a.media_type, len(a.data)) for a in self._attachment_records()
        ]

    @cached_property
    def metadata(self) -> dict[str, dict[str, str]]:
        """Metadata record name → its string map (e.g. ``workbench`` → spec and versions)."""
        if self._scan is not None:
            return dict(self._scan.metadata)
        return {record.name: dict(record.metadata) for record in self._indexed_reader.iter_metadata()}

    # --- messages --------------------------------------------------------------------------------

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Message]]:
        """Yield ``(topic, log_time_ns, message)`` in log-time order (file order among equals).

        Parameters
        ----------
        topics:
            Only these topics; ``None`` for all.

        Raises
        ------
        InputError
            A message does not decode as its schema's type, or a channel is not JSON.
        """
        wanted = None if topics is None else set(topics)
        channels = self._channel_records
        channel_ids = (
            None if wanted is None else {cid for cid, ch in channels.items() if ch.topic in wanted}
        )
        # Heap entries (time, file offset, index in chunk, payload): a chunk enters at its first
        # message time with index -1 and is opened when it reaches the top, so messages stream in
        # time order while at most the chunks overlapping in time are held in memory.
        heap: list[tuple[int, int, int, _ChunkRef | McapMessage]] = []
        for chunk in self._chunk_refs:
            if channel_ids is None or chunk.channel_ids is None or chunk.channel_ids & channel_ids:
                heap.append((chunk.start_ns, chunk.offset, -1, chunk))
        for offset, record in self._loose_messages:
            if channel_ids is None or record.channel_id in channel_ids:
                heap.append((record.log_time, offset, 0, record))
        heapq.heapify(heap)
        while heap:
            _, offset, _, item = heapq.heappop(heap)
            if isinstance(item, _ChunkRef):
                for index, record in enumerate(self._chunk_records(item.offset)):
                    if isinstance(record, McapMessage) and (
                        channel_ids is None or record.channel_id in channel_ids
                    ):
                        heapq.heappush(heap, (record.log_time, offset, index, record))
                continue
            channel = channels[item.channel_id]
            yield channel.topic, item.log_time, self._decode(channel, item)

    # --- opening ---------------------------------------------------------------------------------

    def _open(self) -> None:
        if self.size_bytes == 0:
            raise InputError(f"{self.path} is empty, not an MCAP recording")
        if self._read_at(0, len(MAGIC)) != MAGIC:
            raise InputError(f"{self.path} is not an MCAP recording (no MCAP magic at its start)")
        self.header = self._read_header()
        self.complete = self._has_footer()
        self._summary = self._read_summary() if self.complete else None
        self.indexed = self._summary is not None and bool(self._summary.chunk_indexes)
        self._scan = None if self.indexed else self._scan_records()
        if self._scan is not None:
            self.truncated_bytes = 0 if self.complete else self.size_bytes - self._scan.end_offset
            self.recovered_messages = (
                0 if self.complete else sum(span.count for span in self._scan.spans.values())
            )
        else:
            self.truncated_bytes = 0
            self.recovered_messages = 0

    def _read_header(self) -> Header:
        prefix = self._read_at(len(MAGIC), _RECORD_HEADER.size)
        if len(prefix) < _RECORD_HEADER.size:
            raise InputError(f"{self.path} is an MCAP recording cut short before its header")
        opcode, length = _RECORD_HEADER.unpack(prefix)
        content = self._read_at(len(MAGIC) + _RECORD_HEADER.size, length)
        if opcode != Opcode.HEADER or len(content) < length:
            raise InputError(f"{self.path} is not an MCAP recording: it has no valid header")
        try:
            header: Header = Header.read(ReadDataStream(io.BytesIO(content)))
        except (McapError, struct.error, UnicodeDecodeError) as error:
            raise InputError(f"{self.path} is not an MCAP recording: its header is damaged") from error
        return header

    def _has_footer(self) -> bool:
        footer_size = _RECORD_HEADER.size + _FOOTER_LENGTH
        if self.size_bytes < 2 * len(MAGIC) + footer_size:
            return False
        tail = self._read_at(self.size_bytes - footer_size - len(MAGIC), footer_size + len(MAGIC))
        opcode, length = _RECORD_HEADER.unpack_from(tail)
        return opcode == Opcode.FOOTER and length == _FOOTER_LENGTH and tail.endswith(MAGIC)

    def _read_summary(self) -> Summary | None:
        try:
            summary: Summary | None = self._indexed_reader.get_summary()
            return summary
        except _DAMAGE:
            # A footer pointing at a damaged summary: the data section is still readable.
            return None

    @cached_property
    def _indexed_reader(self) -> SeekingReader:
        self._stream.seek(0)  # the reader checks the magic at the current position
        return SeekingReader(self._stream)

    def _scan_records(self) -> _Scan:
        """Walk the data section record by record, stopping at the first incomplete one."""
        scan = _Scan()
        offset = len(MAGIC)
        while offset + _RECORD_HEADER.size <= self.size_bytes:
            opcode, length = _RECORD_HEADER.unpack(self._read_at(offset, _RECORD_HEADER.size))
            content_offset = offset + _RECORD_HEADER.size
            if content_offset + length > self.size_bytes:
                break  # the record the writer was writing when it died
            if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                break  # the data section ends here; what follows is the summary
            try:
                self._scan_one(scan, offset, opcode, self._read_at(content_offset, length))
            except _DAMAGE:
                break  # a damaged record: nothing after it can be trusted
            offset = content_offset + length
            scan.end_offset = offset
        return scan

    def _scan_one(self, scan: _Scan, offset: int, opcode: int, content: bytes) -> None:
        stream = ReadDataStream(io.BytesIO(content))
        if opcode == Opcode.CHUNK:
            chunk = Chunk.read(stream)
            records = breakup_chunk(chunk, validate_crc=True)
            channel_ids: set[int] = set()
            for record in records:
                self._scan_record(scan, record)
                if isinstance(record, McapMessage):
                    channel_ids.add(record.channel_id)
            if channel_ids:
                scan.chunks.append(
                    _ChunkRef(offset, chunk.message_start_time, chunk.message_end_time,
                              frozenset(channel_ids))
                )
        elif opcode == Opcode.MESSAGE:
            record = McapMessage.read(stream, len(content))
            self._scan_record(scan, record)
            scan.loose_messages.append((offset, record))
        elif opcode == Opcode.SCHEMA:
            self._scan_record(scan, Schema.read(stream))
        elif opcode == Opcode.CHANNEL:
            self._scan_record(scan, Channel.read(stream))
        elif opcode == Opcode.ATTACHMENT:
            attachment = Attachment.read(stream)
            scan.attachments[attachment.name] = attachment
        elif opcode == Opcode.METADATA:
            metadata = Metadata.read(stream)
            scan.metadata[metadata.name] = dict(metadata.metadata)

    @staticmethod
    def _scan_record(scan: _Scan, record: object) -> None:
        if isinstance(record, Schema):
            scan.schemas[record.id] = record
        elif isinstance(record, Channel):
            scan.channels[record.id] = record
        elif isinstance(record, McapMessage):
            scan.spans.setdefault(record.channel_id, _TimeSpan()).add(record.log_time)

    # --- the index, from the summary or from the scan ----------------------------------------------

    @property
    def _indexed_summary(self) -> Summary:
        if self._summary is None:
            raise RuntimeError("an unindexed recording has no summary to read")
        return self._summary

    @cached_property
    def _channel_records(self) -> dict[int, Channel]:
        if self._scan is not None:
            return dict(self._scan.channels)
        return dict(self._indexed_summary.channels)

    @cached_property
    def _schema_records(self) -> dict[int, Schema]:
        if self._scan is not None:
            return dict(self._scan.schemas)
        return dict(self._indexed_summary.schemas)

    @cached_property
    def _chunk_refs(self) -> list[_ChunkRef]:
        if self._scan is not None:
            return list(self._scan.chunks)
        return [
            _ChunkRef(
                index.chunk_start_offset, index.message_start_time, index.message_end_time,
                frozenset(index.message_index_offsets) or None,
            )
            for index in self._indexed_summary.chunk_indexes
        ]

    @cached_property
    def _loose_messages(self) -> list[tuple[int, McapMessage]]:
        return [] if self._scan is None else list(self._scan.loose_messages)

    @cached_property
    def _channel_infos(self) -> dict[int, ChannelInfo]:
        spans = self._scan.spans if self._scan is not None else self._indexed_spans()
        infos = {}
        for channel_id, channel in self._channel_records.items():
            schema = self._schema_records.get(channel.schema_id)
            span = spans.get(channel_id, _TimeSpan())
            infos[channel_id] = ChannelInfo(
                topic=channel.topic,
                schema_name=schema.name if schema is not None else "",
                message_encoding=channel.message_encoding,
                message_count=span.count,
                first_log_time_ns=span.first_ns,
                last_log_time_ns=span.last_ns,
            )
        return infos

    def _indexed_spans(self) -> dict[int, _TimeSpan]:
        """Per-channel counts and time spans from the message indexes (no chunk is opened)."""
        spans: dict[int, _TimeSpan] = {}
        for index in self._indexed_summary.chunk_indexes:
            if not index.message_index_offsets:
                for record in self._chunk_records(index.chunk_start_offset):
                    if isinstance(record, McapMessage):
                        spans.setdefault(record.channel_id, _TimeSpan()).add(record.log_time)
                continue
            for channel_id, offset in index.message_index_offsets.items():
                message_index = MessageIndex.read(ReadDataStream(io.BytesIO(self._record_at(offset))))
                span = spans.setdefault(channel_id, _TimeSpan())
                for log_time, _ in message_index.records:
                    span.add(log_time)
        return spans

    def _attachment_records(self) -> list[Attachment]:
        if self._scan is not None:
            return list(self._scan.attachments.values())
        return list(self._indexed_reader.iter_attachments())

    # --- low-level reads -------------------------------------------------------------------------

    def _read_at(self, offset: int, length: int) -> bytes:
        # Seek and read together, so interleaved message iterators never share a position; never
        # past the end, so that a damaged length field cannot ask for exabytes.
        self._stream.seek(offset)
        return self._stream.read(max(0, min(length, self.size_bytes - offset)))

    def _record_at(self, offset: int) -> bytes:
        """The content of the record at ``offset`` (after its opcode and length)."""
        _, length = _RECORD_HEADER.unpack(self._read_at(offset, _RECORD_HEADER.size))
        content = self._read_at(offset + _RECORD_HEADER.size, length)
        if len(content) < length:
            raise InputError(f"{self.path}: its index points past the end of the file")
        return content

    def _chunk_records(self, offset: int) -> list[Any]:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(self._record_at(offset))))
        records: list[Any] = breakup_chunk(chunk)
        return records

    def _decode(self, channel: Channel, record: McapMessage) -> Message:
        message_type = self._decoders.get(channel.id)
        if message_type is None:
            message_type = self._decoder_for(channel)
        try:
            message = message_type.model_validate_json(record.data)
        except pydantic.ValidationError as error:
            raise InputError(
                f"{self.path}: message on {channel.topic} at {record.log_time} ns does not decode "
                f"as {message_type.type_name}: {error.errors()[0]['msg']}"
            ) from error
        if "frame" not in message.model_fields_set:
            # Written by another tool: the frame index is in the MCAP sequence number.
            message.frame = record.sequence
        return message

    def _decoder_for(self, channel: Channel) -> type[Message]:
        if channel.message_encoding != MESSAGE_ENCODING:
            raise InputError(
                f"{self.path}: channel {channel.topic} is encoded as "
                f"'{channel.message_encoding}'; only JSON channels can be read"
            )
        schema = self._schema_records.get(channel.schema_id)
        schema_name = schema.name if schema is not None else ""
        message_type = self._types.get(schema_name) or _recorded_type(schema_name)
        self._decoders[channel.id] = message_type
        return message_type


_recorded_types: dict[str, type[RecordedMessage]] = {}


def _recorded_type(schema_name: str) -> type[RecordedMessage]:
    """The :class:`RecordedMessage` subclass for an unknown schema name (one per name)."""
    recorded = _recorded_types.get(schema_name)
    if recorded is None:
        recorded = type(
            f"Recorded[{schema_name or 'no schema'}]",
            (RecordedMessage,),
            {"__module__": __name__, "type_name": schema_name or RecordedMessage.type_name},
        )
        _recorded_types[schema_name] = recorded
    return recorded


def describe(path: str | Path) -> dict[str, Any]:
    """Everything ``workbench inspect`` shows about a recording, as JSON-ready data.

    Returns
    -------
    dict
        ``path``, ``size_bytes``, ``library``, ``complete``, ``recovered_messages``,
        ``truncated_bytes``, ``message_count``, ``start_ns``, ``end_ns``, ``duration_s``,
        ``channels`` (topic, schema, encoding, count, first/last log time, frequency),
        ``attachments`` (name, media type, size) and ``metadata``.
    """
    with Recording(path) as recording:
        channels = recording.channels()
        firsts = [c.first_log_time_ns for c in channels if c.first_log_time_ns is not None]
        lasts = [c.last_log_time_ns for c in channels if c.last_log_time_ns is not None]
        start_ns = min(firsts) if firsts else None
        end_ns = max(lasts) if lasts else None
        return {
            "path": str(recording.path),
            "size_bytes": recording.size_bytes,
            "library": recording.header.library,
            "complete": recording.complete,
            "recovered_messages": recording.recovered_messages,
            "truncated_bytes": recording.truncated_bytes,
            "message_count": sum(c.message_count for c in channels),
            "start_ns": start_ns,
            "end_ns": end_ns,
            "duration_s": (end_ns - start_ns) / 1e9 if start_ns is not None and end_ns is not None else 0.0,
            "channels": [
                {
                    "topic": c.topic,
                    "schema": c.schema_name,
                    "message_encoding": c.message_encoding,
                    "message_count": c.message_count,
                    "first_log_time_ns": c.first_log_time_ns,
                    "last_log_time_ns": c.last_log_time_ns,
                    "frequency_hz": c.frequency_hz,
                }
                for c in channels
            ],
            "attachments": [
                {"name": a.name, "media_type": a.media_type, "size_bytes": a.size_bytes}
                for a in recording.attachment_infos
            ],
            "metadata": recording.metadata,
        }
