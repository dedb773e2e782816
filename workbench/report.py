"""The HTML report of a :class:`~workbench.compare.Comparison`: one page, no network.

``write_report(comparison, out_dir)`` writes ``out_dir/index.html`` with inline CSS and PNG plots
beside it: the metrics table, per-frame curves of every run on one time axis, curves such as PCK
against its threshold, label timelines (actions per person), the pictures metrics contribute
(:meth:`~workbench.compare.Metric.figures`: e.g. the frames where runs disagree most, with their
poses drawn on the video) and, when the runs carry sweep metadata, each metric against the swept
param with the runtime beside it. Plots use matplotlib's Agg backend, so no display is needed.
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402 - the backend must be chosen before pyplot loads
from matplotlib.patches import Patch  # noqa: E402

from workbench.compare import Comparison, Figure, RunScores, Score, format_value  # noqa: E402

RUN_COLOURS: tuple[str, ...] = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
)
"""The colour of run ``i`` in every plot and overlay (matplotlib's tab10, without grey/olive)."""

TRUTH_COLOUR = "#222222"
DPI = 110

CSS = """
body { font: 14px/1.45 -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; color: #1d232a;
       margin: 0; background: #f4f6f8; }
header { background: #1d2a38; color: #fff; padding: 18px 32px; }
header h1 { margin: 0 0 4px; font-size: 22px; font-weight: 600; }
header p { margin: 0; color: #b8c4d0; }
main { max-width: 1200px; margin: 0 auto; padding: 8px 32px 40px; }
section { background: #fff; border-radius: 8px; box-shadow: 0 1px 3px rgba(0,0,0,.08);
          padding: 16px 22px; margin: 18px 0; }
h2 { font-size: 17px; margin: 0 0 12px; font-weight: 600; }
h3 { font-size: 14px; margin: 14px 0 6px; color: #475462; font-weight: 600; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
th, td { padding: 4px 12px; text-align: left; border-bottom: 1px solid #e6e9ed; }
th { background: #f0f3f6; font-weight: 600; }
td.num { text-align: right; font-family: ui-monospace, Menlo, Consolas, monospace; }
td.best { color: #0a7a32; font-weight: 700; }
tr.group td { background: #fafbfc; color: #6a7682; font-weight: 600; padding-top: 10px; }
.swatch { display: inline-block; width: 11px; height: 11px; border-radius: 2px; margin-right: 6px;
          vertical-align: -1px; }
img { max-width: 100%; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(270px, 1fr)); gap: 14px; }
figure { margin: 0; }
figcaption { font-size: 12px; color: #56616c; margin-top: 3px; }
.muted { color: #7b8793; }
code { font-size: 12px; background: #f0f3f6; padding: 1px 4px; border-radius: 3px; }
"""


def colour(index: int) -> str:
    """The colour of the ``index``-th run."""
    return RUN_COLOURS[index % len(RUN_COLOURS)]


def write_report(comparison: Comparison, out_dir: Path) -> Path:
    """Write the report of ``comparison`` into ``out_dir`` (created if needed); returns index.html."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sections = [
        _runs_section(comparison),
        _table_section(comparison),
        _per_frame_section(comparison, out_dir),
        _curves_section(comparison, out_dir),
        _tracks_section(comparison, out_dir),
        *_metric_figure_sections(comparison, out_dir),
        _sweep_section(comparison, out_dir),
    ]
    labels = ", ".join(run.label for run in comparison.runs)
    page = (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>Comparison: {html.escape(labels)}</title><style>{CSS}</style></head><body>"
        f"<header><h1>Motion Workbench comparison</h1><p>{html.escape(labels)}</p></header>"
        f"<main>{''.join(s for s in sections if s)}</main></body></html>\n"
    )
    index = out_dir / "index.html"
    index.write_text(page, encoding="utf-8")
    return index


def _section(title: str, body: str) -> str:
    return f"<section><h2>{html.escape(title)}</h2>{body}</section>"


def _swatch(index: int) -> str:
    return f'<span class="swatch" style="background:{colour(index)}"></span>'


def _runs_section(comparison: Comparison) -> str:
    rows = []
    for i, run in enumerate(comparison.runs):
        truth = html.escape(str(run.truth)) if run.truth else '<span class="muted">none</span>'
        rows.append(
            f"<tr><td>{_swatch(i)}{html.escape(run.label)}</td>"
            f"<td>{html.escape(run.metadata.get('spec_name', ''))}</td>"
            f"<td class=\"num\">{len(run.frames)}</td><td><code>{html.escape(str(run.path))}</code></td>"
            f"<td><code>{truth}</code></td></tr>"
        )
    head = "<tr><th>run</th><th>spec</th><th>frames</th><th>recording</th><th>truth</th></tr>"
    return _section("Runs", f"<table>{head}{''.join(rows)}</table>")


def _table_section(comparison: Comparison) -> str:
    head = "<tr><th>value</th>" + "".join(
        f"<th>{_swatch(i)}{html.escape(run.label)}</th>" for i, run in enumerate(comparison.runs)
    ) + "</tr>"
    body = []
    group = None
    titles = {m.name: m.title or m.name for m in comparison.metrics}
    for row in comparison.rows():
        metric, topic, key = row
        if (metric, topic) != group:
            group = (metric, topic)
            where = f" <code>{html.escape(topic)}</code>" if topic else ""
            body.append(
                f'<tr class="group"><td colspan="{len(comparison.runs) + 1}">'
                f"{html.escape(titles.get(metric, metric))}{where}</td></tr>"
            )
        best = comparison.best(row)
        cells = "".join(
            f'<td class="num{" best" if i in best else ""}">{html.escape(comparison.value(run, row)[1])}</td>'
            for i, run in enumerate(comparison.runs)
        )
        body.append(f"<tr><td>{html.escape(key)}</td>{cells}</tr>")
    if not body:
        return _section("Metrics", '<p class="muted">No metric applied to these recordings.</p>')
    note = '<p class="muted">Best value of each row in green.</p>' if len(comparison.runs) > 1 else ""
    return _section("Metrics", f"<table>{head}{''.join(body)}</table>{note}")


def _score_keys(comparison: Comparison) -> list[tuple[str, str]]:
    """Every (metric, topic) some run has a score for, in first-seen order."""
    seen: dict[tuple[str, str], None] = {}
    for run in comparison.runs:
        for score in run.scores:
            seen.setdefault((score.metric, score.topic), None)
    return list(seen)


def _scores(comparison: Comparison, key: tuple[str, str]) -> list[tuple[int, RunScores, Score]]:
    return [
        (i, run, score)
        for i, run in enumerate(comparison.runs)
        if (score := run.score(*key)) is not None
    ]


def _slug(*parts: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", "-".join(parts).lower()).strip("-") or "figure"


def _save(fig: Any, out_dir: Path, name: str) -> str:
    fig.savefig(out_dir / name, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return name


def _img(name: str, alt: str) -> str:
    return f'<img src="{html.escape(name)}" alt="{html.escape(alt)}">'


def _title(comparison: Comparison, key: tuple[str, str]) -> str:
    metric = next((m for m in comparison.metrics if m.name == key[0]), None)
    title = (metric.title or metric.name) if metric else key[0]
    return f"{title} {key[1]}".strip()


def _style(ax: Any) -> None:
    ax.grid(True, color="#e3e7eb", linewidth=0.8)
    ax.set_axisbelow(True)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)


def _per_frame_section(comparison: Comparison, out_dir: Path) -> str:
    parts = []
    for key in _score_keys(comparison):
        scored = _scores(comparison, key)
        names = list(dict.fromkeys(n for _, _, s in scored for n in s.per_frame))
        if not names:
            continue
        fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.3 * len(names)), sharex=True, squeeze=False)
        for ax, name in zip(axes[:, 0], names, strict=True):
            for i, run, score in scored:
                series = score.per_frame.get(name)
                if series is not None and len(series.frames):
                    ax.plot(series.frames, series.values, color=colour(i), linewidth=1.3, label=run.label)
            label = next(s.per_frame[name].label for _, _, s in scored if name in s.per_frame)
            ax.set_ylabel(name, fontsize=9)
            ax.set_title(label, fontsize=9, loc="left", color="#56616c")
            _style(ax)
        axes[-1, 0].set_xlabel("frame")
        axes[0, 0].legend(loc="upper right", fontsize=8, frameon=False, ncol=len(scored))
        fig.tight_layout()
        image = _save(fig, out_dir, f"frames-{_slug(*key)}.png")
        parts.append(f"<h3>{html.escape(_title(comparison, key))}</h3>{_img(image, 'per-frame values')}")
    return _section("Per frame, all runs on one time axis", "".join(parts)) if parts else ""


def _curves_section(comparison: Comparison, out_dir: Path) -> str:
    figures = []
    for key in _score_keys(comparison):
        scored = _scores(comparison, key)
        for name in dict.fromkeys(n for _, _, s in scored for n in s.curves):
            fig, ax = plt.subplots(figsize=(5.2, 3.4))
            xlabel = ylabel = ""
            for i, run, score in scored:
                curve = score.curves.get(name)
                if curve is not None:
                    ax.plot(curve.x, curve.y, color=colour(i), linewidth=1.8, marker="o", markersize=3, label=run.label)
                    xlabel, ylabel = curve.xlabel, curve.ylabel
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.set_ylim(-0.02, 1.02)
            _style(ax)
            ax.legend(fontsize=8, frameon=False, loc="lower right")
            ax.set_title(_title(comparison, key), fontsize=10)
            fig.tight_layout()
            image = _save(fig, out_dir, f"curve-{_slug(*key, name)}.png")
            figures.append(f"<figure>{_img(image, name)}<figcaption>{html.escape(ylabel)} against "
                           f"{html.escape(xlabel)}</figcaption></figure>")
    if not figures:
        return ""
    return _section("Curves", f'<div class="grid" style="grid-template-columns:repeat(auto-fill,minmax(420px,1fr))">{"".join(figures)}</div>')


def _segments(frames: Sequence[int], labels: Sequence[str | None]) -> Iterable[tuple[int, int, str | None]]:
    """Runs of equal labels as ``(first frame, length, label)``."""
    start = 0
    for i in range(1, len(frames) + 1):
        if i == len(frames) or labels[i] != labels[start] or frames[i] != frames[i - 1] + 1:
            yield int(frames[start]), int(frames[i - 1]) - int(frames[start]) + 1, labels[start]
            start = i


def _tracks_section(comparison: Comparison, out_dir: Path) -> str:
    parts = []
    for key in _score_keys(comparison):
        scored = _scores(comparison, key)
        for name in dict.fromkeys(n for _, _, s in scored for n in s.tracks):
            rows: list[tuple[str, Any]] = []
            truth = next((s.truth_tracks[name] for _, _, s in scored if name in s.truth_tracks), None)
            if truth is not None:
                rows.append(("truth", truth))
            rows += [(run.label, s.tracks[name]) for _, run, s in scored if name in s.tracks]
            labels = sorted({lab for _, track in rows for lab in track.labels if lab is not None})
            palette = plt.get_cmap("Set2")
            colours = {lab: palette(n % 8) for n, lab in enumerate(labels)}
            fig, ax = plt.subplots(figsize=(10, 0.55 * len(rows) + 1.1))
            for r, (_, track) in enumerate(rows):
                for first, length, lab in _segments(track.frames.tolist(), list(track.labels)):
                    ax.broken_barh([(first - 0.5, length)], (len(rows) - 1 - r - 0.38, 0.76),
                                   color=colours[lab] if lab is not None else "#ffffff",
                                   edgecolor="#c4cbd2" if lab is None else "none", linewidth=0.6)
            ax.set_yticks(range(len(rows)), [r[0] for r in reversed(rows)], fontsize=9)
            ax.set_xlabel("frame")
            for side in ("top", "right", "left"):
                ax.spines[side].set_visible(False)
            handles = [Patch(color=colours[lab], label=lab) for lab in labels]
            ax.legend(handles=handles, fontsize=8, frameon=False, ncol=min(len(labels), 8),
                      loc="upper center", bbox_to_anchor=(0.5, -0.35 if len(rows) < 3 else -0.2))
            fig.tight_layout()
            image = _save(fig, out_dir, f"timeline-{_slug(*key, name)}.png")
            parts.append(f"<h3>{html.escape(_title(comparison, key))}: {html.escape(name)}</h3>"
                         f"{_img(image, 'label timeline')}")
    return _section("Timelines", "".join(parts)) if parts else ""


def _metric_figure_sections(comparison: Comparison, out_dir: Path) -> list[str]:
    sections = []
    for metric in comparison.metrics:
        figures: list[Figure] = metric.figures(comparison, out_dir)
        if not figures:
            continue
        cells = "".join(
            f"<figure>{_img(f.image, f.title)}<figcaption><b>{html.escape(f.title)}</b> "
            f"{html.escape(f.caption)}</figcaption></figure>"
            for f in figures
        )
        legend = " ".join(
            f"{_swatch(i)}{html.escape(run.label)}" for i, run in enumerate(comparison.runs)
        )
        title = f"{metric.title or metric.name}: frames to look at"
        sections.append(_section(title, f"<p>{legend} <span class=\"muted\">(truth in white)</span></p>"
                                        f'<div class="grid">{cells}</div>'))
    return sections


def _headline(score: Score) -> str | None:
    return next(iter(score.summary), None)


def _sweep_section(comparison: Comparison, out_dir: Path) -> str:
    swept = [run for run in comparison.runs if run.sweep]
    if len(swept) < 2:
        return ""
    params = list(dict.fromkeys(p for run in swept for p in run.sweep))
    keys = [k for k in _score_keys(comparison) if k[0] != "speed"]
    parts = []
    for param in params:
        runs = [r for r in swept if param in r.sweep and _is_number(r.sweep[param])]
        runs.sort(key=lambda r: float(r.sweep[param]))
        if len(runs) < 2:
            continue
        x = [float(r.sweep[param]) for r in runs]
        runtime = [1000.0 * r.seconds / len(r.frames) if len(r.frames) else math.nan for r in runs]
        plotted = []
        for key in keys:
            headline = next((h for r in runs if (s := r.score(*key)) and (h := _headline(s))), None)
            if headline is None:
                continue
            values = [(s.summary.get(headline, math.nan) if (s := r.score(*key)) else math.nan) for r in runs]
            plotted.append((key, headline, values))
        if not plotted:
            continue
        fig, axes = plt.subplots(1, len(plotted), figsize=(5.0 * len(plotted), 3.4), squeeze=False)
        for ax, (key, headline, values) in zip(axes[0], plotted, strict=True):
            ax.plot(x, values, color=RUN_COLOURS[0], marker="o", linewidth=1.8)
            ax.set_xlabel(param)
            ax.set_ylabel(headline, color=RUN_COLOURS[0])
            ax.set_title(_title(comparison, key), fontsize=10)
            _style(ax)
            twin = ax.twinx()
            twin.plot(x, runtime, color=RUN_COLOURS[1], marker="s", linestyle="--", linewidth=1.4)
            twin.set_ylabel("ms per frame", color=RUN_COLOURS[1])
            twin.spines["top"].set_visible(False)
        fig.tight_layout()
        image = _save(fig, out_dir, f"sweep-{_slug(param)}.png")
        head = f"<tr><th>{html.escape(param)}</th>" + "".join(
            f"<th>{html.escape(h)} <span class=\"muted\">{html.escape(k[1])}</span></th>" for k, h, _ in plotted
        ) + "<th>ms / frame</th><th>run</th></tr>"
        rows = "".join(
            f"<tr><td class=\"num\">{html.escape(str(r.sweep[param]))}</td>"
            + "".join(
                f"<td class=\"num\">{html.escape(format_value(v[n], percent=_percent(r, k, h)))}</td>"
                for k, h, v in plotted
            )
            + f"<td class=\"num\">{runtime[n]:.2f}</td><td>{html.escape(r.label)}</td></tr>"
            for n, r in enumerate(runs)
        )
        parts.append(f"<h3>{html.escape(param)}</h3>{_img(image, 'sweep')}<table>{head}{rows}</table>")
    return _section("Sweep", "".join(parts)) if parts else ""


def _percent(run: RunScores, key: tuple[str, str], summary_key: str) -> bool:
    score = run.score(*key)
    return score is not None and summary_key in score.percent


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
