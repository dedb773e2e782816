"""Compare recorded runs with each other and with ground truth, frame by frame.

A :class:`Metric` is what a plugin registers through the ``register_metrics`` hook. It names the
record type it reads from a run (every channel of that type is offered to it, so a run with two
``Pose2D`` outputs is scored twice) and the truth topic it scores against, and turns the messages
into :class:`Score` objects: scalars for the table, per-frame series, curves and label timelines
for the report. The engine knows nothing of what the messages mean::

    class Agreement(Metric):
        name = "agreement"
        run_type = "motion.Pose2D"
        truth_topic = "/truth/pose2d"

        def evaluate(self, run, truth, frames):
            return [Score(self.name, topic, summary={...}) for topic in run]

:func:`compare` reads the runs, lines them up with the truth by frame index (never by position, so
a run that drops a frame is still compared frame for frame) and returns a :class:`Comparison` with
a JSON form (:meth:`Comparison.to_json`) and a side-by-side terminal table
(:meth:`Comparison.table`); :func:`workbench.report.write_report` turns it into HTML.
"""

from __future__ import annotations

import abc
import json
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from workbench.errors import InputError
from workbench.messages import Message, Timing
from workbench.plugins import default_registry
from workbench.recording import Recording

TIMING_TYPE = Timing.type_name
TRUTH_PREFIX = "/truth/"


@dataclass(frozen=True)
class Stream:
    """The messages of one channel, keyed by the frame index each message carries."""

    topic: str
    messages: Mapping[int, Message]

    @property
    def frames(self) -> np.ndarray:
        """The frame indices present, ascending."""
        return np.array(sorted(self.messages), dtype=np.int64)

    def at(self, frame: int) -> Message | None:
        """The message of ``frame``, or ``None`` when the channel has none for it."""
        return self.messages.get(frame)

    def __len__(self) -> int:
        return len(self.messages)


@dataclass(frozen=True)
class Series:
    """A per-frame value: ``values[i]`` belongs to frame ``frames[i]``; NaN where undefined."""

    frames: np.ndarray
    values: np.ndarray
    label: str = ""


@dataclass(frozen=True)
class Curve:
    """A curve of a run's metric over a parameter, e.g. PCK as a function of its threshold."""

    x: np.ndarray
    y: np.ndarray
    xlabel: str
    ylabel: str


@dataclass(frozen=True)
class LabelTrack:
    """A categorical per-frame sequence (e.g. one person's action labels); ``None`` = no label."""

    frames: np.ndarray
    labels: Sequence[str | None]


@dataclass
class Score:
    """What one metric says about one channel of one run (``topic`` is ``""`` for a whole run).

    ``summary`` holds the scalars the table shows, in order; ``percent`` names those shown as
    percentages and ``lower_is_better`` those where smaller wins (the others: larger wins).
    ``tracks`` and ``truth_tracks`` are label sequences under the same keys, so a report can draw
    a run's timeline under the truth's.
    """

    metric: str
    topic: str
    summary: dict[str, float] = field(default_factory=dict)
    per_frame: dict[str, Series] = field(default_factory=dict)
    curves: dict[str, Curve] = field(default_factory=dict)
    tracks: dict[str, LabelTrack] = field(default_factory=dict)
    truth_tracks: dict[str, LabelTrack] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)
    percent: frozenset[str] = frozenset()
    lower_is_better: frozenset[str] = frozenset()

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready form (NaN and infinities become ``null``)."""
        return {
            "metric": self.metric,
            "topic": self.topic,
            "summary": {key: _finite(value) for key, value in self.summary.items()},
            "per_frame": {
                name: {"frames": series.frames.tolist(), "values": [_finite(v) for v in series.values]}
                for name, series in self.per_frame.items()
            },
            "curves": {
                name: {
                    "x": [_finite(v) for v in curve.x],
                    "y": [_finite(v) for v in curve.y],
                    "xlabel": curve.xlabel,
                    "ylabel": curve.ylabel,
                }
                for name, curve in self.curves.items()
            },
            "tracks": {
                name: {"frames": track.frames.tolist(), "labels": list(track.labels)}
                for name, track in self.tracks.items()
            },
            "details": _json_ready(self.details),
        }


@dataclass(frozen=True)
class Figure:
    """A picture a metric contributes to the report: a PNG in the report's folder."""

    title: str
    image: str
    caption: str = ""


class Metric(abc.ABC):
    """A metric ``workbench compare`` computes; registered through the ``register_metrics`` hook.

    ``run_type`` is the record type name (``Message.type_name`` as recorded) the metric reads; every
    channel of a run with that type, except ``/truth/...`` ones, is passed to :meth:`evaluate`.
    ``truth_topic`` is the truth channel it scores against, or ``None`` for a metric of the run
    alone; a metric with a truth topic is skipped when a run has no truth.
    """

    name: ClassVar[str]
    title: ClassVar[str] = ""
    run_type: ClassVar[str]
    truth_topic: ClassVar[str | None] = None

    def accepts(self, topic: str, schema_name: str) -> bool:
        """Whether this metric reads the run channel ``topic`` of type ``schema_name``."""
        return schema_name == self.run_type and not topic.startswith(TRUTH_PREFIX)

    @abc.abstractmethod
    def evaluate(
        self, run: Mapping[str, Stream], truth: Stream | None, frames: np.ndarray
    ) -> list[Score]:
        """Score the accepted channels of one run.

        ``frames`` are the indices of the frames the run processed (the union over every channel
        read from it); a channel without a message for one of them dropped that frame.
        """

    def figures(self, comparison: Comparison, out_dir: Path) -> list[Figure]:
        """Pictures for the report, saved as PNGs into ``out_dir`` (none unless overridden)."""
        return []


@dataclass
class RunScores:
    """One run as compared: where it came from, the frames it processed and its scores.

    ``streams`` and ``truth_streams`` keep the messages the metrics read, so report figures can
    draw them without reading the recordings again.
    """

    path: Path
    label: str
    truth: Path | None
    frames: np.ndarray
    metadata: dict[str, str]
    scores: list[Score]
    seconds: float
    streams: dict[str, Stream] = field(repr=False, default_factory=dict)
    truth_streams: dict[str, Stream] = field(repr=False, default_factory=dict)

    @property
    def sweep(self) -> dict[str, Any]:
        """The swept params this run was made with (metadata key ``sweep``), or ``{}``."""
        text = self.metadata.get("sweep")
        if not text:
            return {}
        value = json.loads(text)
        return value if isinstance(value, dict) else {}

    def score(self, metric: str, topic: str) -> Score | None:
        """This run's score of ``metric`` on ``topic``, if it has one."""
        return next((s for s in self.scores if s.metric == metric and s.topic == topic), None)


@dataclass
class Comparison:
    """The runs compared, with the metrics that scored them."""

    runs: list[RunScores]
    metrics: list[Metric]

    def rows(self) -> list[tuple[str, str, str]]:
        """Every ``(metric, topic, summary key)`` any run has, in first-seen order."""
        seen: dict[tuple[str, str, str], None] = {}
        for run in self.runs:
            for score in run.scores:
                for key in score.summary:
                    seen.setdefault((score.metric, score.topic, key), None)
        return list(seen)

    def value(self, run: RunScores, row: tuple[str, str, str]) -> tuple[float | None, str]:
        """A run's value of a table row and its text (``—`` when the run lacks it)."""
        score = run.score(row[0], row[1])
        if score is None or row[2] not in score.summary:
            return None, "—"
        number = score.summary[row[2]]
        return number, format_value(number, percent=row[2] in score.percent)

    def best(self, row: tuple[str, str, str]) -> set[int]:
        """Indices of the runs with the best value of ``row`` (empty when fewer than two have one)."""
        values = [self.value(run, row)[0] for run in self.runs]
        finite = [v for v in values if v is not None and math.isfinite(v)]
        if len(finite) < 2 or min(finite) == max(finite):
            return set()
        score = next(s for r in self.runs if (s := r.score(row[0], row[1])) is not None)
        target = min(finite) if row[2] in score.lower_is_better else max(finite)
        return {i for i, v in enumerate(values) if v == target}

    def to_dict(self) -> dict[str, Any]:
        """The comparison as JSON-ready data: per run its files, frames and scores."""
        return {
            "runs": [
                {
                    "label": run.label,
                    "path": str(run.path),
                    "truth": str(run.truth) if run.truth else None,
                    "frames": len(run.frames),
                    "seconds": run.seconds,
                    "sweep": run.sweep,
                    "spec": run.metadata.get("spec_name"),
                    "scores": [score.to_dict() for score in run.scores],
                }
                for run in self.runs
            ]
        }

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), indent=indent)

    def table(self) -> str:
        """The summary values of every run side by side, one row per metric value."""
        header = ["metric", "topic", "value", *(run.label for run in self.runs)]
        lines = [header]
        for row in self.rows():
            best = self.best(row)
            cells = [
                text + (" *" if i in best else "")
                for i, run in enumerate(self.runs)
                for text in (self.value(run, row)[1],)
            ]
            lines.append([row[0], row[1] or "(run)", row[2], *cells])
        widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
        numeric = range(3, len(header))
        rendered = []
        for n, line in enumerate(lines):
            cells = [
                cell.rjust(widths[i]) if i in numeric else cell.ljust(widths[i])
                for i, cell in enumerate(line)
            ]
            rendered.append("  ".join(cells).rstrip())
            if n == 0:
                rendered.append("  ".join("-" * w for w in widths))
        frames = "  ".join(f"{run.label}: {len(run.frames)} frames" for run in self.runs)
        footer = f"{frames}   (* best)" if len(self.runs) > 1 else frames
        return "\n".join([*rendered, "", footer])


def format_value(value: float, *, percent: bool = False) -> str:
    """How the table prints a metric value."""
    if not math.isfinite(value):
        return "—" if math.isnan(value) else ("∞" if value > 0 else "-∞")
    if percent:
        return f"{value * 100:.1f}%"
    if value == int(value) and abs(value) < 1e9:
        return str(int(value))
    return f"{value:.4g}"


def compare(
    runs: Sequence[Path],
    truth: Path | None = None,
    metrics: Sequence[Metric] | None = None,
    types: Mapping[str, type[Message]] | None = None,
) -> Comparison:
    """Score each run with each metric, against ``truth`` or the truth its metadata names.

    ``metrics`` defaults to every registered metric and ``types`` (message classes by schema name,
    to decode the recordings) to every registered message type.

    Raises :class:`workbench.InputError` when a recording cannot be read, or when a truth has
    fewer frames than a run it scores (rather than scoring a truncated run).
    """
    if not runs:
        raise InputError("compare needs at least one run recording")
    chosen = list(metrics) if metrics is not None else load_metrics()
    decoders = dict(types) if types is not None else _registered_types()
    truths: dict[Path, Recording] = {}
    labels = run_labels([Path(p) for p in runs])
    scored = []
    try:
        for path, label in zip(runs, labels, strict=True):
            run_path = Path(path)
            with Recording(run_path, decoders) as recording:
                truth_path = Path(truth) if truth is not None else _truth_of(recording, run_path)
                truth_recording = None
                if truth_path is not None:
                    if truth_path not in truths:
                        truths[truth_path] = Recording(truth_path, decoders)
                    truth_recording = truths[truth_path]
                scored.append(_score_run(run_path, label, recording, truth_path, truth_recording, chosen))
    finally:
        for opened in truths.values():
            opened.close()
    return Comparison(runs=scored, metrics=chosen)


def load_metrics() -> list[Metric]:
    """Every metric the installed plugins register through ``register_metrics``."""
    return [m for m in default_registry().metrics.values() if isinstance(m, Metric)]


def run_labels(paths: Sequence[Path]) -> list[str]:
    """Short distinct names for runs: the file stem, with parent folders added until unique."""
    depth = 1
    while True:
        labels = ["/".join(p.with_suffix("").parts[-depth:]) for p in paths]
        if len(set(labels)) == len(labels) or depth > max(len(p.parts) for p in paths):
            return labels
        depth += 1


def _registered_types() -> dict[str, type[Message]]:
    return dict(default_registry().message_types)


def _truth_of(recording: Recording, run_path: Path) -> Path | None:
    """The truth recording a run's metadata names, relative paths taken from the run's folder."""
    named = _workbench_metadata(recording).get("truth")
    if not named:
        return None
    candidate = Path(named)
    if candidate.is_absolute() or candidate.exists():
        return candidate
    beside = run_path.parent / candidate
    return beside if beside.exists() else candidate


def _workbench_metadata(recording: Recording) -> dict[str, str]:
    """The recording's ``workbench`` metadata record (spec name, input, truth, sweep, versions)."""
    record: Mapping[str, str] = recording.metadata.get("workbench", {})
    return dict(record)


def _read(recording: Recording, topics: Iterable[str]) -> dict[str, Stream]:
    wanted = sorted(set(topics))
    if not wanted:
        return {}
    collected: dict[str, dict[int, Message]] = {topic: {} for topic in wanted}
    messages: Iterator[tuple[str, int, Message]] = recording.messages(topics=wanted)
    for topic, _, message in messages:
        collected[topic][message.frame] = message
    return {topic: Stream(topic, by_frame) for topic, by_frame in collected.items()}


def _score_run(
    run_path: Path,
    label: str,
    recording: Recording,
    truth_path: Path | None,
    truth: Recording | None,
    metrics: Sequence[Metric],
) -> RunScores:
    topics = recording.topics()
    accepted = {
        metric.name: [t for t, schema in topics.items() if metric.accepts(t, schema)]
        for metric in metrics
    }
    timing_topics = [t for t, schema in topics.items() if schema == TIMING_TYPE]
    streams = _read(recording, [t for ts in accepted.values() for t in ts] + timing_topics)
    frames = np.array(
        sorted({f for stream in streams.values() for f in stream.messages}), dtype=np.int64
    )
    truth_topics = truth.topics() if truth is not None else {}
    needed = [
        m.truth_topic for m in metrics
        if m.truth_topic and m.truth_topic in truth_topics and accepted[m.name]
    ]
    truth_streams = _read(truth, needed) if truth is not None else {}
    for topic, stream in truth_streams.items():
        _check_covers(stream, frames, truth_path, topic, run_path)
    scores: list[Score] = []
    for metric in metrics:
        if not accepted[metric.name]:
            continue
        truth_stream = truth_streams.get(metric.truth_topic) if metric.truth_topic else None
        if metric.truth_topic and truth_stream is None:
            continue
        run_streams = {t: streams[t] for t in accepted[metric.name]}
        scores.extend(metric.evaluate(run_streams, truth_stream, frames))
    seconds = sum(
        float(getattr(m, "seconds", 0.0)) for t in timing_topics for m in streams[t].messages.values()
    )
    return RunScores(
        path=run_path,
        label=label,
        truth=truth_path,
        frames=frames,
        metadata=_workbench_metadata(recording),
        scores=scores,
        seconds=seconds,
        streams=streams,
        truth_streams=truth_streams,
    )


def _check_covers(
    truth: Stream, frames: np.ndarray, truth_path: Path | None, topic: str, run_path: Path
) -> None:
    """A truth must hold every frame the run processed: scoring fewer would hide the shortfall."""
    missing = np.setdiff1d(frames, truth.frames)
    if missing.size == 0:
        return
    span = f"frames {frames[0]}–{frames[-1]}" if frames.size > 1 else f"frame {frames[0]}"
    raise InputError(
        f"truth {truth_path} has {len(truth)} frames on {topic} but run {run_path} has "
        f"{frames.size} ({span}); {missing.size} of them, from frame {missing[0]} on, have no truth"
    )


def _finite(value: Any) -> float | None:
    number = float(value)
    return number if math.isfinite(number) else None


def _json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_ready(value.tolist())
    if isinstance(value, (float, np.floating)):
        return _finite(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def run_compare_cli(
    runs: Sequence[Path], truth: Path | None, as_json: bool, report_dir: Path | None
) -> int:
    """``workbench compare RUN.mcap... [--truth T] [--json] [--report DIR]``: print the table (or
    the JSON) and write the report when asked; returns the exit code."""
    # Imported here: the report module builds on this one, and loads matplotlib only when asked.
    from workbench.report import write_report

    comparison = compare(runs, truth)
    print(comparison.to_json() if as_json else comparison.table())
    if report_dir is not None:
        index = write_report(comparison, report_dir)
        if not as_json:
            print(f"\nreport: {index}")
    return 0
