"""The streaming executor: frames flow through one or more graphs in topological order.

Several graphs run together as one *plan*: nodes with the same identity (same plugin, version,
params and upstream) are executed once and feed every graph that contains them. Messages are joined
by frame index, so a windowed node that answers frame ``t`` only once it has seen ``t + k`` delays its
consumers without misaligning them; only the frames that windows need stay in memory.

A node can be served instead of executed: from a recording (``replay``) whose embedded identities
match, or from the on-disk cache keyed by identity and the content hash of the run's input files.
"""

from __future__ import annotations

import collections
import fnmatch
import hashlib
import json
import pickle
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from workbench.errors import NodeFailure, SpecError, WorkbenchError
from workbench.graph import Graph, GraphNode
from workbench.messages import Message, Timing
from workbench.node import Context, Kind, Node, Window
from workbench.recording import Recorder, Recording

FrameOutputs = dict[str, Message]


@dataclass
class NodeStats:
    node: str
    plugin: str
    frames: int = 0
    seconds: float = 0.0
    served_from: str = "executed"  # or "replay", "cache"
    shared_by: int = 1

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("inf")


@dataclass
class RunResult:
    """What one graph's run produced."""

    spec_name: str
    frames: int
    seconds: float
    stats: dict[str, NodeStats]
    recording: Path | None
    interrupted: bool = False
    warnings: list[str] = field(default_factory=list)


@dataclass
class _Sink:
    recorder: Recorder
    topics: dict[str, str]  # out-port -> topic, only the recorded ones
    timing_topic: str | None
    node_id: str


class _Unit:
    """One node of the merged plan: executed, or served from a replay/cache."""

    def __init__(self, node: GraphNode, index: int) -> None:
        self.node = node
        self.index = index
        self.id = node.id
        self.kind = node.kind
        self.instance: Node | None = None
        self.served: Iterator[tuple[int, FrameOutputs]] | None = None
        self.served_from = "executed"
        self.in_ports: dict[str, tuple[int, str]] = {}
        self.absent_ports: tuple[str, ...] = tuple(p for p in node.type.inputs if p not in node.inputs)
        self.consumers: list[tuple[_Unit, str, str]] = []
        self.sinks: list[_Sink] = []
        self.pending: dict[int, dict[str, Message]] = {}
        self.next_in = 0
        self.next_out = 0
        self.window: Window | None = None
        self.buffer: collections.deque[tuple[int, dict[str, Message]]] = collections.deque()
        self.out_types = {p: o.type for p, o in node.type.outputs.items()}
        self.stats = NodeStats(node.id, node.plugin)
        self.cache_file: IO[bytes] | None = None
        self.cache_path: Path | None = None
        self.needed = True
        self.last_seconds: float | None = None

    @property
    def is_root(self) -> bool:
        return self.served is not None or self.kind is Kind.SOURCE


class _Plan:
    def __init__(self, graphs: Sequence[Graph]) -> None:
        self.units: list[_Unit] = []
        self.by_identity: dict[str, _Unit] = {}
        self.maps: list[dict[str, _Unit]] = []
        for graph in graphs:
            mapping: dict[str, _Unit] = {}
            for node_id in graph.order:
                node = graph.nodes[node_id]
                unit = self.by_identity.get(node.identity)
                if unit is None:
                    unit = _Unit(node, len(self.units))
                    self.units.append(unit)
                    self.by_identity[node.identity] = unit
                    for port, edge in node.inputs.items():
                        upstream = mapping[edge.node]
                        unit.in_ports[port] = (upstream.index, edge.port)
                        upstream.consumers.append((unit, port, edge.port))
                else:
                    unit.stats.shared_by += 1
                mapping[node_id] = unit
            self.maps.append(mapping)


def _hash_inputs(inputs: Mapping[str, str]) -> str:
    digest = hashlib.sha256()
    for key in sorted(inputs):
        path = Path(inputs[key])
        files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
        digest.update(key.encode())
        for file in files:
            digest.update(str(file.name).encode())
            if file.exists():
                with file.open("rb") as handle:
                    while block := handle.read(1 << 20):
                        digest.update(block)
    return digest.hexdigest()[:16]


def _served_from_recording(recording: Recording, topics: dict[str, str]) -> Iterator[tuple[int, FrameOutputs]]:
    """Per-frame outputs of one node from a recording: ``topics`` maps topic -> out-port."""
    current: FrameOutputs = {}
    frame, stamp = -1, 0
    for topic, time_ns, record in recording.messages(list(topics)):
        if record.frame != frame and current:
            yield stamp, current
            current = {}
        frame, stamp = record.frame, time_ns
        current[topics[topic]] = record
    if current:
        yield stamp, current


def _served_from_cache(path: Path) -> Iterator[tuple[int, FrameOutputs]]:
    with path.open("rb") as handle:
        while True:
            try:
                _, time_ns, outputs = pickle.load(handle)
            except EOFError:
                return
            yield time_ns, outputs


class Executor:
    """Runs graphs together; see the module docstring.

    ``records`` gives, per graph, the MCAP path to write (or None); ``metadata`` extra key/values per
    graph for the recording's ``workbench`` metadata record.
    """

    def __init__(
        self,
        graphs: Sequence[Graph],
        inputs: Mapping[str, str],
        *,
        records: Sequence[Path | None] | None = None,
        metadata: Sequence[Mapping[str, str]] | None = None,
        versions: Mapping[str, str] | None = None,
        replay: Path | None = None,
        cache_dir: Path | None = None,
        max_frames: int | None = None,
        on_frame: Callable[[int], None] | None = None,
        on_warning: Callable[[str], None] | None = None,
    ) -> None:
        self.graphs = list(graphs)
        self.inputs = dict(inputs)
        self.records = (
            list(records) if records is not None
            else [Path(g.spec.record.path) if g.spec.record.path else None for g in graphs]
        )
        self.metadata = list(metadata) if metadata is not None else [{} for _ in graphs]
        self.versions = dict(versions or {})
        self.replay = replay
        self.cache_dir = cache_dir
        self.max_frames = max_frames
        self.on_frame = on_frame
        self.warnings: list[str] = []
        self._on_warning = on_warning
        self.plan = _Plan(self.graphs)
        self.recorders: list[Recorder | None] = []
        self.frame_times: dict[int, int] = {}

    # -- set-up -------------------------------------------------------------------------------
    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        if self._on_warning is not None:
            self._on_warning(text)

    def _serve_from_replay(self) -> None:
        if self.replay is None:
            return
        types = {
            t.record_type().type_name: t.record_type() for u in self.plan.units for t in u.out_types.values()
        }
        recording = Recording(self.replay, types=types)
        identities: dict[str, str] = json.loads(recording.metadata.get("workbench", {}).get("identities", "{}"))
        present = recording.topics()
        for unit in self.plan.units:
            recorded_id = next((n for n, ident in identities.items() if ident == unit.node.identity), None)
            if recorded_id is None:
                continue
            topics = {f"/{recorded_id}/{p}": p for p in unit.out_types}
            if all(t in present for t in topics):
                unit.served = self._typed(unit, _served_from_recording(recording, topics))
                unit.served_from = "replay"

    def _typed(self, unit: _Unit, frames: Iterator[tuple[int, FrameOutputs]]) -> Iterator[tuple[int, FrameOutputs]]:
        for time_ns, outputs in frames:
            yield time_ns, {
                port: msg if isinstance(msg, unit.out_types[port]) else unit.out_types[port].from_record(msg)
                for port, msg in outputs.items()
            }

    def _serve_from_cache(self) -> None:
        if self.cache_dir is None:
            return
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        salt = f"{_hash_inputs(self.inputs)}-{self.max_frames}"
        for unit in self.plan.units:
            if unit.served is not None:
                continue
            path = self.cache_dir / f"{unit.node.identity}-{salt}.pkl"
            if path.exists():
                unit.served = _served_from_cache(path)
                unit.served_from = "cache"
            else:
                unit.cache_path = path

    def _mark_needed(self, recorded: set[int]) -> None:
        for unit in reversed(self.plan.units):
            unit.needed = unit.kind is Kind.SINK or unit.index in recorded or any(
                c.needed and c.served is None for c, _, _ in unit.consumers
            )

    def _open_recorders(self) -> set[int]:
        recorded: set[int] = set()
        for graph, path, extra, mapping in zip(self.graphs, self.records, self.metadata, self.plan.maps, strict=True):
            if path is None:  # nothing recorded: the user wants every node to run
                self.recorders.append(None)
                recorded.update(unit.index for unit in mapping.values())
                continue
            meta = {
                "spec_name": graph.spec.name,
                "spec_path": str(graph.spec.path),
                "identities": json.dumps({n: graph.nodes[n].identity for n in graph.order}),
                "versions": json.dumps(self.versions),
                "max_frames": str(self.max_frames or ""),
                **{f"input.{k}": v for k, v in self.inputs.items()},
                **({"truth": str(Path(self.inputs["truth"]).resolve())} if "truth" in self.inputs else {}),
                **extra,
            }
            recorder = Recorder(
                path,
                attachments={"pipeline.yaml": graph.spec.to_yaml().encode()},
                metadata={"workbench": meta},
            )
            self.recorders.append(recorder)
            patterns = graph.spec.record.channels
            for topic, (node_id, port) in graph.topics().items():
                if any(fnmatch.fnmatchcase(topic, pat) for pat in patterns):
                    unit = mapping[node_id]
                    sink = next((s for s in unit.sinks if s.recorder is recorder and s.node_id == node_id), None)
                    if sink is None:
                        timing = f"/{node_id}/_timing" if graph.spec.record.timings else None
                        sink = _Sink(recorder, {}, timing, node_id)
                        unit.sinks.append(sink)
                    sink.topics[port] = topic
                    recorded.add(unit.index)
        return recorded

    def _start(self, unit: _Unit) -> None:
        node = unit.node

        def warn(text: str, node_id: str = unit.id) -> None:
            self._warn(f"node '{node_id}': {text}")

        context = Context(node_id=unit.id, inputs=self.inputs, warn=warn)
        try:
            unit.instance = node.type(node.params, context)
            if unit.kind is Kind.WINDOWED:
                unit.window = unit.instance.window()
        except WorkbenchError:
            raise
        except Exception as exc:
            raise NodeFailure(unit.id, node.plugin, None, exc) from exc
        if unit.cache_path is not None:
            unit.cache_file = unit.cache_path.with_suffix(".partial").open("wb")

    # -- running ------------------------------------------------------------------------------
    def _emit(self, unit: _Unit, frame: int, outputs: FrameOutputs, seconds: float | None) -> None:
        time_ns = self.frame_times.get(frame, 0)
        for sink in unit.sinks:
            for port, topic in sink.topics.items():
                sink.recorder.write(topic, outputs[port], time_ns)
            if sink.timing_topic is not None and seconds is not None:
                sink.recorder.write(sink.timing_topic, Timing(frame=frame, node=sink.node_id, seconds=seconds), time_ns)
        if unit.cache_file is not None:
            pickle.dump((frame, time_ns, outputs), unit.cache_file, protocol=pickle.HIGHEST_PROTOCOL)
        for consumer, port, out_port in unit.consumers:
            if consumer.needed and consumer.served is None:
                consumer.pending.setdefault(frame, {})[port] = outputs[out_port]

    def _fire(self, unit: _Unit, frame: int, inputs: dict[str, Any]) -> None:
        assert unit.instance is not None
        for port in unit.absent_ports:
            inputs[port] = None
        outputs, seconds = self._timed(unit, frame, unit.instance.process, frame, **inputs)
        self._check(unit, frame, outputs)
        self._emit(unit, frame, outputs, seconds)

    @staticmethod
    def _timed(unit: _Unit, frame: int, call: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, float]:
        """``call(...)`` timed into the unit's stats; its exceptions become a NodeFailure at ``frame``."""
        start = time.perf_counter()
        try:
            result = call(*args, **kwargs)
        except WorkbenchError:
            raise
        except Exception as exc:
            raise NodeFailure(unit.id, unit.node.plugin, frame, exc) from exc
        seconds = time.perf_counter() - start
        unit.stats.seconds += seconds
        if result is not None:
            unit.stats.frames += 1
        return result, seconds

    def _check(self, unit: _Unit, frame: int, outputs: Any) -> None:
        if not isinstance(outputs, dict):
            raise NodeFailure(unit.id, unit.node.plugin, frame, TypeError(f"process() returned {type(outputs).__name__}, not a dict of messages"))
        for port, expected in unit.out_types.items():
            msg = outputs.get(port)
            if msg is None:
                raise NodeFailure(unit.id, unit.node.plugin, frame, TypeError(f"no message on output port '{port}'"))
            if not isinstance(msg, expected):
                raise NodeFailure(
                    unit.id, unit.node.plugin, frame,
                    TypeError(f"output port '{port}' got {type(msg).__name__}, expected {expected.type_name}"),
                )
            msg.frame = frame

    def _drain(self, unit: _Unit, ended: bool) -> None:
        needed_ports = len(unit.in_ports)
        while True:
            got = unit.pending.get(unit.next_in)
            if got is None or len(got) < needed_ports:
                break
            del unit.pending[unit.next_in]
            if unit.window is None:
                self._fire(unit, unit.next_in, got)
            else:
                unit.buffer.append((unit.next_in, got))
            unit.next_in += 1
        if unit.window is not None:
            self._fire_windows(unit, ended)

    def _fire_windows(self, unit: _Unit, ended: bool) -> None:
        window = unit.window
        assert window is not None
        last = unit.next_in - 1
        while unit.next_out <= last and (ended or unit.next_out + window.after <= last):
            centre = unit.next_out
            lo, hi = centre - window.before, centre + window.after
            frames = [inputs for f, inputs in unit.buffer if lo <= f <= hi]
            lists = {port: [inputs[port] for inputs in frames] for port in unit.in_ports}
            self._fire(unit, centre, lists)
            unit.next_out += 1
            while unit.buffer and unit.buffer[0][0] < unit.next_out - window.before:
                unit.buffer.popleft()

    def _root_frames(self, unit: _Unit) -> Iterator[tuple[int, FrameOutputs]]:
        if unit.served is not None:
            yield from unit.served
            return
        assert unit.instance is not None
        iterator = unit.instance.frames()
        frame = 0
        while True:
            item, unit.last_seconds = self._timed(unit, frame, next, iterator, None)
            if item is None:
                return
            frame += 1
            yield item

    def length(self) -> int | None:
        """The number of frames the run will have, when its sources know it."""
        lengths = [u.instance.length() for u in self.plan.units if u.instance is not None and u.kind is Kind.SOURCE and u.needed]
        known = [n for n in lengths if n is not None]
        total = min(known) if known else None
        if self.max_frames is not None:
            total = self.max_frames if total is None else min(total, self.max_frames)
        return total

    def prepare(self) -> None:
        """Serve what can be served, open the recordings and start the nodes."""
        self._serve_from_replay()
        self._serve_from_cache()
        recorded = self._open_recorders()
        self._mark_needed(recorded)
        for unit in self.plan.units:
            unit.stats.served_from = unit.served_from
            if unit.needed and unit.served is None:
                self._start(unit)
        if not any(u.is_root and u.needed for u in self.plan.units):
            raise SpecError("the graph has no source node", where=str(self.graphs[0].spec.path))

    def run(self) -> list[RunResult]:
        """Run to the end of the shortest source (or ``max_frames``); always closes recordings."""
        started = time.perf_counter()
        interrupted = False
        completed = False
        frames = 0
        try:
            self.prepare()
            roots = [u for u in self.plan.units if u.is_root and u.needed]
            streams = [self._root_frames(u) for u in roots]
            inner = [u for u in self.plan.units if u.needed and not u.is_root]
            while self.max_frames is None or frames < self.max_frames:
                items = []
                for stream in streams:
                    item = next(stream, None)
                    if item is None:
                        break
                    items.append(item)
                if len(items) < len(streams):
                    break
                self.frame_times[frames] = items[0][0]
                for unit, (_, outputs) in zip(roots, items, strict=True):
                    if unit.served is None:
                        self._check(unit, frames, outputs)
                    self._emit(unit, frames, outputs, unit.last_seconds)
                for unit in inner:
                    if unit.served is None:
                        self._drain(unit, ended=False)
                frames += 1
                if self.on_frame is not None:
                    self.on_frame(frames)
            for unit in inner:
                if unit.served is None:
                    self._drain(unit, ended=True)
            completed = True
        except KeyboardInterrupt:
            interrupted = True
        finally:
            self._finish(completed)
        elapsed = time.perf_counter() - started
        results = []
        for graph, mapping, path in zip(self.graphs, self.plan.maps, self.records, strict=True):
            stats = {node_id: mapping[node_id].stats for node_id in graph.order}
            results.append(RunResult(graph.spec.name, frames, elapsed, stats, path, interrupted, list(self.warnings)))
        return results

    def _finish(self, completed: bool) -> None:
        errors: list[BaseException] = []
        for unit in self.plan.units:
            if unit.instance is not None:
                try:
                    unit.instance.close()
                except Exception as exc:  # closing must not hide the run's own outcome
                    errors.append(exc)
            if unit.cache_file is not None and unit.cache_path is not None:
                unit.cache_file.close()
                partial = unit.cache_path.with_suffix(".partial")
                if completed:
                    partial.replace(unit.cache_path)
                else:
                    partial.unlink(missing_ok=True)
        for recorder in self.recorders:
            if recorder is not None:
                recorder.close()


def run_graphs(graphs: Sequence[Graph], inputs: Mapping[str, str], **options: Any) -> list[RunResult]:
    """Build an :class:`Executor` for ``graphs`` and run it."""
    return Executor(graphs, inputs, **options).run()


__all__ = ["Executor", "NodeStats", "RunResult", "run_graphs"]
