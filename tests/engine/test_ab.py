"""A/B files and sweeps: variants run together, shared upstream nodes execute once."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from workbench.ab import expand_specs, run_variants
from workbench.errors import SpecError
from workbench.plugins import load_registry
from workbench.recording import Recording

BASE = """\
name: numbers
nodes:
  - id: count
    plugin: example.counter
    params: {frames: 9}
  - id: double
    plugin: example.scale
    in: {x: count.count}
  - id: smooth
    plugin: example.window_sum
    in: {x: double.y}
    params: {window: 3}
"""

AB = """\
name: ab_window
base: base.yaml
variants:
  narrow: {}
  wide:
    nodes:
      - id: smooth
        params: {window: 7}
"""

pytestmark = pytest.mark.usefixtures("example_plugin")


def test_variants_share_upstream_and_record_separately(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text(BASE)
    (tmp_path / "ab.yaml").write_text(AB)
    variants, results = run_variants([tmp_path / "ab.yaml"], inputs=[], out_dir=tmp_path / "runs")
    assert [v.spec.name for v in variants] == ["ab_window/narrow", "ab_window/wide"]
    narrow, wide = results
    assert narrow.stats["double"] is wide.stats["double"] and narrow.stats["double"].frames == 9
    assert narrow.stats["smooth"] is not wide.stats["smooth"]
    sums = {
        v.spec.name: [m.value for _, _, m in Recording(v.record).messages(["/smooth/sum"])] for v in variants
    }
    assert sums["ab_window/narrow"][4] == 2 * (3 + 4 + 5)
    assert sums["ab_window/wide"][4] == 2 * (1 + 2 + 3 + 4 + 5 + 6 + 7)
    assert Recording(variants[1].record).metadata["workbench"]["variant"] == "ab_window/wide"


def test_a_list_of_values_is_a_sweep(tmp_path: Path) -> None:
    (tmp_path / "sweep.yaml").write_text(BASE.replace("window: 3", "window: [1, 3, 5]"))
    expanded = expand_specs([tmp_path / "sweep.yaml"], load_registry())
    assert [point for _, point in expanded] == [{"smooth.window": 1}, {"smooth.window": 3}, {"smooth.window": 5}]
    assert expanded[2][0].name == "numbers[smooth.window=5]"
    variants, results = run_variants([tmp_path / "sweep.yaml"], inputs=[], out_dir=tmp_path / "runs")
    assert len({id(r.stats["count"]) for r in results}) == 1
    assert json.loads(Recording(variants[0].record).metadata["workbench"]["sweep"]) == {"smooth.window": 1}


def test_a_sweep_with_an_invalid_value_names_it(tmp_path: Path) -> None:
    (tmp_path / "sweep.yaml").write_text(BASE.replace("window: 3", "window: [1, 4]"))
    with pytest.raises(SpecError, match="param 'window' input should be a valid integer|param 'window'"):
        run_variants([tmp_path / "sweep.yaml"], inputs=[], out_dir=tmp_path / "runs")
