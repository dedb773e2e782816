"""Property: the spec loader raises nothing but its own SpecError, whatever YAML it is given."""

from __future__ import annotations

import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workbench.errors import SpecError
from workbench.graph import build_graph
from workbench.plugins import load_registry
from workbench.spec import load_spec

scalars = st.one_of(st.none(), st.booleans(), st.integers(-5, 20), st.text(max_size=12), st.floats(allow_nan=False))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3), max_leaves=8)
node = st.fixed_dictionaries(
    {},
    optional={
        "id": st.one_of(st.sampled_from(["a", "b", "count", "smooth"]), st.text(max_size=6)),
        "plugin": st.one_of(st.sampled_from(["example.counter", "example.window_sum", "example.scale"]), st.text(max_size=8)),
        "in": st.dictionaries(st.sampled_from(["x", "a", "b"]), st.sampled_from(["a.count", "count.count", "b.y", "nope", ""]), max_size=2),
        "params": st.dictionaries(st.sampled_from(["frames", "window", "factor", "other"]), values, max_size=2),
    },
)
specs = st.one_of(
    values,
    st.fixed_dictionaries({}, optional={"name": scalars, "nodes": st.lists(node, max_size=4), "record": values, "inputs": values}),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=specs, raw=st.text(max_size=80))
def test_random_specs_raise_only_spec_errors(example_plugin, data, raw) -> None:
    registry = load_registry()
    with tempfile.TemporaryDirectory() as tmp:
        for text in (yaml.safe_dump(data), raw):
            path = Path(tmp) / "random.yaml"
            path.write_text(text)
            try:
                build_graph(load_spec(path), registry)
            except SpecError as exc:
                assert str(exc).startswith(str(path)), str(exc)
