"""A/B runs: several specs (variants of an A/B file, sweep points, or plain specs) run together.

Nodes they share — same identity — execute once; each variant records its own MCAP, and the runs
are then compared side by side.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from workbench.executor import Executor, RunResult
from workbench.graph import Graph, build_graph
from workbench.pipeline import package_versions, parse_inputs
from workbench.plugins import Registry, default_registry
from workbench.spec import (
    Spec,
    apply_overrides,
    expand_sweep,
    is_variants_file,
    load_spec,
    load_variants,
    substitute_inputs,
    sweep_axes,
)


@dataclass
class Variant:
    """One run of an A/B: its spec, its sweep point (empty when not swept) and its recording."""

    spec: Spec
    sweep: dict[str, Any]
    record: Path


def _accepts(spec: Spec, registry: Registry) -> Any:
    def accepts(node_id: str, param: str, value: Any) -> bool:
        node = spec.node(node_id)
        node_type = registry.node_types.get(node.plugin)
        if node_type is None:
            return False
        try:
            node_type.Params.model_validate({**node.params, param: value})
        except ValidationError as exc:
            return not any(e["loc"][:1] == (param,) for e in exc.errors())
        return True

    return accepts


def slug(name: str) -> str:
    """A file-name-safe form of a variant name."""
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", name).strip("_") or "run"


def expand_specs(paths: Sequence[str | Path], registry: Registry) -> list[tuple[Spec, dict[str, Any]]]:
    """Every spec to run: A/B files give their variants, lists of param values their sweep points."""
    specs: list[Spec] = []
    for path in paths:
        specs.extend(load_variants(path) if is_variants_file(path) else [load_spec(path)])
    expanded: list[tuple[Spec, dict[str, Any]]] = []
    for spec in specs:
        expanded.extend((variant, point) for point, variant in expand_sweep(spec, sweep_axes(spec, _accepts(spec, registry))))
    return expanded


def check_specs(path: str | Path, registry: Registry) -> list[Graph]:
    """Type-check every spec a file stands for (a spec, an A/B file's variants, a sweep's points)."""
    graphs = []
    for spec, _ in expand_specs([path], registry):
        placeholders = {name: f"<{name}>" for name in spec.inputs}
        graphs.append(build_graph(substitute_inputs(spec, placeholders), registry))
    return graphs


def plan_variants(
    paths: Sequence[str | Path],
    *,
    inputs: Sequence[str],
    out_dir: Path,
    overrides: Sequence[str] = (),
    registry: Registry | None = None,
) -> tuple[list[Variant], list[Graph], dict[str, str]]:
    """Load, expand and type-check every variant; recordings go to ``out_dir/<variant>.mcap``."""
    registry = registry or default_registry()
    variants: list[Variant] = []
    graphs: list[Graph] = []
    bound: dict[str, str] = {}
    names: set[str] = set()
    for spec, point in expand_specs(paths, registry):
        spec = apply_overrides(spec, overrides)
        bound = parse_inputs(spec, inputs)
        graphs.append(build_graph(substitute_inputs(spec, bound), registry))
        name = slug(spec.name)
        while name in names:
            name += "_"
        names.add(name)
        variants.append(Variant(spec, point, out_dir / f"{name}.mcap"))
    return variants, graphs, bound


def run_variants(
    paths: Sequence[str | Path],
    *,
    inputs: Sequence[str],
    out_dir: Path,
    overrides: Sequence[str] = (),
    max_frames: int | None = None,
    registry: Registry | None = None,
    **callbacks: Any,
) -> tuple[list[Variant], list[RunResult]]:
    """Run every variant together, shared nodes once, each recording its own MCAP."""
    registry = registry or default_registry()
    variants, graphs, bound = plan_variants(paths, inputs=inputs, out_dir=out_dir, overrides=overrides, registry=registry)
    out_dir.mkdir(parents=True, exist_ok=True)
    metadata = [
        {"variant": v.spec.name, **({"sweep": json.dumps(v.sweep)} if v.sweep else {})} for v in variants
    ]
    executor = Executor(
        graphs, bound, records=[v.record for v in variants], metadata=metadata,
        versions=package_versions(registry), max_frames=max_frames, **callbacks,
    )
    return variants, executor.run()
