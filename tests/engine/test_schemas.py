"""schemas/ holds the generated JSON Schemas; this fails when they drift from the models."""

from __future__ import annotations

import json
from pathlib import Path

from workbench.cli import write_schemas
from workbench.plugins import load_registry

SCHEMAS = Path(__file__).resolve().parents[2] / "schemas"


def test_checked_in_schemas_match_the_models(tmp_path: Path) -> None:
    registry = load_registry(only="")
    write_schemas(registry, tmp_path)
    generated = {p.relative_to(tmp_path): p.read_text() for p in tmp_path.rglob("*.json")}
    shipped = {p.relative_to(SCHEMAS): p.read_text() for p in SCHEMAS.rglob("*.json") if "foxglove" not in p.parts}
    stale = sorted(str(p) for p in generated if shipped.get(p) != generated[p])
    assert not stale, f"schemas/ is stale for {stale}: run `workbench schema --out schemas`"
    extra = sorted(str(p) for p in shipped if p not in generated)
    assert not extra, f"schemas/ has files no model generates: {extra}"


def test_pipeline_schema_describes_the_spec() -> None:
    schema = json.loads((SCHEMAS / "pipeline.schema.json").read_text())
    assert schema["title"] == "workbench.Pipeline"
    assert "nodes" in schema["properties"]
