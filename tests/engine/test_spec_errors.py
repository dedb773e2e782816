"""Every kind of bad spec is rejected before any frame flows, with file:line, node and field."""

from __future__ import annotations

from pathlib import Path

import pytest

from workbench.errors import SpecError
from workbench.pipeline import load_graph

GOOD = """\
name: numbers
nodes:
  - id: count
    plugin: example.counter
    params: {frames: 5}
  - id: double
    plugin: example.scale
    in: {x: count.count}
  - id: smooth
    plugin: example.window_sum
    in: {x: double.y}
    params:
      window: 3
"""


def write(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(tmp_path: Path, text: str) -> str:
    with pytest.raises(SpecError) as info:
        load_graph(write(tmp_path, text), require_inputs=False)
    return str(info.value)


@pytest.mark.usefixtures("example_plugin")
class TestBadSpecs:
    def test_good_spec_loads(self, tmp_path: Path) -> None:
        graph, _ = load_graph(write(tmp_path, GOOD), require_inputs=False)
        assert graph.order == ["count", "double", "smooth"]

    def test_malformed_yaml_names_the_line(self, tmp_path: Path) -> None:
        message = error_of(tmp_path, "nodes:\n  - id: a\n    plugin: [unclosed\n")
        assert message.startswith(f"{tmp_path / 'spec.yaml'}:")
        assert "malformed YAML" in message

    def test_wrong_shape(self, tmp_path: Path) -> None:
        assert "must be a mapping" in error_of(tmp_path, "- just\n- a list\n")
        message = error_of(tmp_path, "nodes:\n  - id: a\n    plugin: example.counter\n    colour: red\n")
        assert message == f"{tmp_path / 'spec.yaml'}:4: node 'a': field 'colour' extra inputs are not permitted"

    def test_unknown_plugin_suggests_close_names(self, tmp_path: Path) -> None:
        message = error_of(tmp_path, GOOD.replace("example.scale", "example.scal"))
        assert message.startswith(
            f"{tmp_path / 'spec.yaml'}:7: node 'double': unknown plugin 'example.scal' "
            "(did you mean 'example.scale'"
        )

    def test_port_type_mismatch(self, tmp_path: Path) -> None:
        text = GOOD + "  - id: label\n    plugin: example.label\n    in: {x: count.count}\n"
        text += "  - id: bad\n    plugin: example.scale\n    in: {x: label.text}\n"
        message = error_of(tmp_path, text)
        assert message == (
            f"{tmp_path / 'spec.yaml'}:19: node 'bad': input 'x' expects example.Number "
            "but 'label.text' gives example.Text"
        )

    def test_subtype_is_accepted(self, tmp_path: Path) -> None:
        graph, _ = load_graph(write(tmp_path, GOOD), require_inputs=False)
        assert graph.nodes["double"].inputs["x"].node == "count"  # Count feeds a Number port

    def test_unknown_input_port_and_unknown_upstream(self, tmp_path: Path) -> None:
        assert "unknown input port 'z'" in error_of(tmp_path, GOOD.replace("{x: count.count}", "{z: count.count}"))
        message = error_of(tmp_path, GOOD.replace("{x: count.count}", "{x: cuont.count}"))
        assert "unknown node 'cuont' (did you mean 'count'?)" in message
        message = error_of(tmp_path, GOOD.replace("{x: count.count}", "{x: count.value}"))
        assert "unknown output port 'value' of node 'count'" in message

    def test_unconnected_required_port(self, tmp_path: Path) -> None:
        message = error_of(tmp_path, GOOD.replace("    in: {x: count.count}\n", ""))
        assert message == (
            f"{tmp_path / 'spec.yaml'}:6: node 'double': required input 'x' (example.Number) is not connected"
        )

    def test_cycle(self, tmp_path: Path) -> None:
        text = GOOD.replace("{x: count.count}", "{x: smooth.sum}")
        message = error_of(tmp_path, text)
        assert "the graph has a cycle: " in message
        assert "double" in message and "smooth" in message

    def test_duplicate_ids(self, tmp_path: Path) -> None:
        message = error_of(tmp_path, GOOD.replace("id: smooth", "id: double"))
        assert message == f"{tmp_path / 'spec.yaml'}:9: node 'double': duplicate node id"

    def test_invalid_param_value(self, tmp_path: Path) -> None:
        message = error_of(tmp_path, GOOD.replace("window: 3", "window: 4"))
        assert message == (
            f"{tmp_path / 'spec.yaml'}:13: node 'smooth': param 'window' must be an odd integer >= 1 (got 4)"
        )

    def test_unknown_param(self, tmp_path: Path) -> None:
        message = error_of(tmp_path, GOOD.replace("window: 3", "windwo: 3"))
        assert message == (
            f"{tmp_path / 'spec.yaml'}:13: node 'smooth': param 'windwo' is not a param of this plugin"
        )

    def test_set_on_missing_node_and_bad_value(self, tmp_path: Path) -> None:
        path = write(tmp_path, GOOD)
        with pytest.raises(SpecError, match="--set nope.window=3: no node 'nope'"):
            load_graph(path, overrides=["nope.window=3"], require_inputs=False)
        with pytest.raises(SpecError) as info:
            load_graph(path, overrides=["smooth.window=8"], require_inputs=False)
        assert str(info.value) == (
            "--set smooth.window=8: node 'smooth': param 'window' must be an odd integer >= 1 (got 8)"
        )

    def test_set_is_typed_by_the_param_model(self, tmp_path: Path) -> None:
        graph, _ = load_graph(write(tmp_path, GOOD), overrides=["smooth.window=5"], require_inputs=False)
        assert graph.nodes["smooth"].params.window == 5

    def test_extends_overrides_a_node_in_a_few_lines(self, tmp_path: Path) -> None:
        write(tmp_path, GOOD, "base.yaml")
        variant = write(
            tmp_path, "extends: base.yaml\nname: wide\nnodes:\n  - id: smooth\n    params: {window: 7}\n",
            "wide.yaml",
        )
        graph, _ = load_graph(variant, require_inputs=False)
        assert graph.spec.name == "wide"
        assert graph.nodes["smooth"].params.window == 7
        assert graph.nodes["double"].identity == load_graph(tmp_path / "base.yaml", require_inputs=False)[0].nodes["double"].identity
        bad = write(tmp_path, "extends: base.yaml\nnodes:\n  - id: smooth\n    params: {window: 2}\n", "bad.yaml")
        with pytest.raises(SpecError) as info:
            load_graph(bad, require_inputs=False)
        assert str(info.value).startswith(f"{bad}:4: node 'smooth': param 'window'")

    def test_input_reference_without_input(self, tmp_path: Path) -> None:
        text = "inputs: {video: a file}\n" + GOOD.replace("params: {frames: 5}", "params: {frames: 5}")
        text = text.replace("plugin: example.scale\n", "plugin: example.scale\n    params: {factor: '${input.nothing}'}\n")
        with pytest.raises(SpecError, match="refers to input 'nothing'"):
            load_graph(write(tmp_path, text), require_inputs=True)


@pytest.mark.usefixtures("example_plugin")
def test_a_variant_that_swaps_the_plugin_starts_from_its_own_params(tmp_path: Path) -> None:
    write(tmp_path, GOOD, "base.yaml")
    swap = write(
        tmp_path,
        "extends: base.yaml\nnodes:\n  - id: smooth\n    plugin: example.running_sum\n    in: {x: double.y}\n",
        "swap.yaml",
    )
    graph, _ = load_graph(swap, require_inputs=False)
    assert graph.nodes["smooth"].plugin == "example.running_sum"
    assert graph.nodes["smooth"].inputs["x"].node == "double"
