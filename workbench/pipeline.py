"""From a spec path and the CLI's words to a checked graph, and running it.

``--input PATH`` binds the spec's first declared input; ``--input NAME=PATH`` any one. A *dataset
folder* (a directory holding ``truth.mcap`` or a file named after an input) binds its files by
stem: ``DIR/video.mp4`` is ``input.video`` and ``DIR/truth.mcap`` is ``input.truth``. Any other
directory (a folder of images) is bound as it is.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from workbench.errors import InputError
from workbench.executor import Executor, RunResult
from workbench.graph import Graph, build_graph
from workbench.plugins import Registry, default_registry
from workbench.spec import Spec, apply_overrides, bind_inputs, load_spec, substitute_inputs


def dataset_inputs(folder: Path) -> dict[str, str]:
    """The named files of a dataset folder: stem -> path (``video.mp4`` -> ``video``)."""
    named: dict[str, str] = {}
    for item in sorted(folder.iterdir()):
        if item.is_file() and not item.name.startswith("."):
            named.setdefault(item.stem, str(item))
    return named


def parse_inputs(spec: Spec, given: Sequence[str]) -> dict[str, str]:
    """Bind ``--input`` words to the spec's declared inputs; see the module docstring."""
    declared = list(spec.inputs)
    bound: dict[str, str] = {}
    for word in given:
        name, sep, value = word.partition("=")
        if not sep or "/" in name or not name.isidentifier():
            name, value = (declared[0] if declared else "video"), word
        path = Path(value)
        named = dataset_inputs(path) if path.is_dir() else {}
        if any(k in spec.inputs or k == "truth" for k in named):
            media = [k for k, v in named.items() if not v.endswith(".mcap")]
            if name not in named and media:
                named[name] = named.pop(media[0])
            bound.update({k: v for k, v in named.items() if k in spec.inputs or k == "truth"})
            if name not in bound:
                raise InputError(f"input '{name}': dataset folder '{path}' holds no file for it")
        elif not path.exists():
            raise InputError(f"input '{name}': no such file '{value}'")
        else:
            bound[name] = value
    return bind_inputs(spec, bound)


def load_graph(
    spec_path: str | Path,
    *,
    inputs: Sequence[str] = (),
    overrides: Sequence[str] = (),
    registry: Registry | None = None,
    require_inputs: bool = True,
) -> tuple[Graph, dict[str, str]]:
    """Load, override, bind and type-check a spec. ``require_inputs=False`` is for ``validate``."""
    registry = registry or default_registry()
    spec = apply_overrides(load_spec(spec_path), overrides)
    bound = parse_inputs(spec, inputs)
    if not require_inputs:
        placeholders = {k: bound.get(k, f"<{k}>") for k in spec.inputs}
        return build_graph(substitute_inputs(spec, placeholders), registry), bound
    return build_graph(substitute_inputs(spec, bound), registry), bound


def package_versions(registry: Registry) -> dict[str, str]:
    """Distribution name -> version of every loaded plugin (and the engine)."""
    from workbench import __version__

    versions = {"motion-workbench": __version__}
    for info in registry.plugins:
        versions[info.distribution] = info.version
    return versions


def run_pipeline(
    spec_path: str | Path,
    *,
    inputs: Sequence[str] = (),
    overrides: Sequence[str] = (),
    record: str | Path | None = None,
    max_frames: int | None = None,
    replay: Path | None = None,
    cache_dir: Path | None = None,
    registry: Registry | None = None,
    metadata: Mapping[str, str] | None = None,
    **callbacks: Any,
) -> RunResult:
    """Run one spec; ``record`` overrides the spec's own record path."""
    registry = registry or default_registry()
    graph, bound = load_graph(spec_path, inputs=inputs, overrides=overrides, registry=registry)
    path = Path(record) if record is not None else (Path(graph.spec.record.path) if graph.spec.record.path else None)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
    executor = Executor(
        [graph], bound, records=[path], metadata=[dict(metadata or {})],
        versions=package_versions(registry), replay=replay, cache_dir=cache_dir,
        max_frames=max_frames, **callbacks,
    )
    return executor.run()[0]
