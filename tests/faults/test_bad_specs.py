"""Bad specs: one sentence naming file:line, node and field; exit code 2; no traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

GOOD = """\
name: faults
nodes:
  - id: count
    plugin: example.counter
    params: {frames: 5}
  - id: smooth
    plugin: example.window_sum
    in: {x: count.count}
    params: {window: 3}
"""

CASES = {
    "malformed_yaml": (
        "nodes:\n  - id: a\n    plugin: [unclosed\n",
        "{spec}:4: malformed YAML: expected ',' or ']', but got '<stream end>'",
    ),
    "wrong_shape": ("- a list\n- not a mapping\n", "{spec}:1: a pipeline spec must be a mapping with 'nodes', got list"),
    "nodes_not_a_list": ("nodes: {a: 1}\n", "{spec}:1: field 'nodes' input should be a valid list (got {{'a': 1}})"),
    "unknown_plugin": (
        GOOD.replace("example.window_sum", "example.windowsum"),
        "{spec}:7: node 'smooth': unknown plugin 'example.windowsum' (did you mean 'example.window_sum'?)",
    ),
    "port_type_mismatch": (
        GOOD + "  - id: label\n    plugin: example.label\n    in: {x: count.count}\n"
        "  - id: bad\n    plugin: example.scale\n    in: {x: label.text}\n",
        "{spec}:15: node 'bad': input 'x' expects example.Number but 'label.text' gives example.Text",
    ),
    "cycle": (
        GOOD + "  - id: add\n    plugin: example.add\n    in: {a: smooth.sum, b: add.sum}\n",
        "{spec}:12: node 'add': the graph has a cycle: add -> add",
    ),
    "bad_param_value": (
        GOOD.replace("window: 3", "window: 4"),
        "{spec}:9: node 'smooth': param 'window' must be an odd integer >= 1 (got 4)",
    ),
    "unknown_param": (
        GOOD.replace("window: 3", "widnow: 3"),
        "{spec}:9: node 'smooth': param 'widnow' is not a param of this plugin",
    ),
    "unconnected_port": (
        GOOD.replace("    in: {x: count.count}\n", ""),
        "{spec}:6: node 'smooth': required input 'x' (example.Number) is not connected",
    ),
    "duplicate_id": (GOOD.replace("id: smooth", "id: count"), "{spec}:6: node 'count': duplicate node id"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_validate_rejects(cli, tmp_path: Path, case: str) -> None:
    text, expected = CASES[case]
    spec = tmp_path / f"{case}.yaml"
    spec.write_text(text)
    outcome = cli("validate", spec)
    assert outcome.code == 2
    assert outcome.err.strip() == "error: " + expected.format(spec=spec)
    assert "Traceback" not in outcome.err
    assert cli("run", spec).code == 2


def test_set_on_a_missing_node(cli, tmp_path: Path) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(GOOD)
    outcome = cli("run", spec, "--set", "smoth.window=5")
    assert outcome.code == 2
    assert outcome.err.strip() == (
        f"error: {spec}: --set smoth.window=5: no node 'smoth' in the spec (nodes: count, smooth)"
    )


def test_missing_spec_file(cli, tmp_path: Path) -> None:
    outcome = cli("validate", tmp_path / "nope.yaml")
    assert (outcome.code, outcome.err.strip()) == (2, f"error: {tmp_path / 'nope.yaml'}: spec file not found")


def test_debug_shows_the_traceback(cli, tmp_path: Path) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(GOOD.replace("window: 3", "window: 4"))
    outcome = cli("--debug", "validate", spec)
    assert outcome.code == 2 and "Traceback" in outcome.err
