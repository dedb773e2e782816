"""Plugins load through entry points, the built-ins exactly as a third party's."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from workbench.plugins import load_registry


def test_third_party_plugin_is_discovered_through_its_entry_point(example_plugin: dict[str, str]) -> None:
    registry = load_registry()
    info = next(p for p in registry.plugins if p.name == "example")
    assert info.distribution == "workbench-example" and info.version == "0.3.1"
    assert "example.counter" in registry.node_types
    assert registry.node_plugin["example.counter"] is info
    assert "example.Number" in registry.message_types


def test_builtins_are_registered_through_the_same_entry_points(example_plugin: dict[str, str]) -> None:
    registry = load_registry()
    builtin = {p.name: p for p in registry.plugins if p.distribution == "motion-workbench"}
    assert {"messages", "video"} <= set(builtin)
    assert builtin["video"].node_types and "video.file" in registry.node_types


def test_only_variable_narrows_what_loads(example_plugin: dict[str, str]) -> None:
    registry = load_registry(only="example")
    assert [p.name for p in registry.plugins] == ["example"]
    assert all(name.startswith("example.") for name in registry.node_types)


def test_a_broken_plugin_is_named_and_the_others_still_load(example_site: Path, example_plugin: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    site = tmp_path / "site"
    dist = site / "broken_plugin-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[workbench.plugins]\nbroken = broken_plugin_module\n")
    (site / "broken_plugin_module.py").write_text("raise ImportError('needs libfoo, which is not installed')\n")
    monkeypatch.syspath_prepend(str(site))
    registry = load_registry()
    broken = next(p for p in registry.plugins if p.name == "broken")
    assert broken.error == "ImportError: needs libfoo, which is not installed"
    assert "example.counter" in registry.node_types


def test_plugins_command_lists_ports_params_and_versions(workbench_cli) -> None:
    done = workbench_cli("plugins", "--json", env_extra={"WORKBENCH_PLUGINS": "example"})
    assert done.returncode == 0, done.stderr
    listing = json.loads(done.stdout)
    window = next(n for n in listing["node_types"] if n["name"] == "example.window_sum")
    assert window["package"] == "workbench-example" and window["version"] == "0.3.1"
    assert window["kind"] == "windowed"
    assert window["inputs"] == {"x": {"type": "example.Number", "required": True}}
    assert window["outputs"] == {"sum": "example.Number"}
    assert window["params"]["window"]["default"] == 3
