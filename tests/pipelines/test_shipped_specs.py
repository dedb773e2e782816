"""Every spec in pipelines/ loads and type-checks, with every A/B variant and sweep point."""

from __future__ import annotations

from pathlib import Path

import pytest

from workbench.ab import check_specs
from workbench.plugins import load_registry

PIPELINES = sorted((Path(__file__).resolve().parents[2] / "pipelines").glob("*.yaml"))


@pytest.mark.parametrize("path", PIPELINES, ids=[p.stem for p in PIPELINES])
def test_shipped_spec_type_checks(path: Path) -> None:
    graphs = check_specs(path, load_registry())
    assert graphs and all(g.order for g in graphs)


def test_ab_specs_share_their_features() -> None:
    registry = load_registry()
    detected, uniform = check_specs(PIPELINES[0].parent / "ab_candidates.yaml", registry)
    for node in ("source", "motion", "face", "skin"):
        assert detected.nodes[node].identity == uniform.nodes[node].identity
    assert detected.nodes["candidates"].identity != uniform.nodes["candidates"].identity
