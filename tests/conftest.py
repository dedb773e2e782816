"""Shared fixtures: the example third-party plugin made discoverable through real metadata."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from tests.entry_points import write_dist_info

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_SRC = ROOT / "tests" / "thirdparty_plugin" / "src"
SHARED_DATA = ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def example_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    site = tmp_path_factory.mktemp("site")
    write_dist_info(site, "workbench-example", "0.3.1", "example", "workbench_example")
    return site


@pytest.fixture
def example_plugin(example_site: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Make the example plugin importable and discoverable in-process and in subprocesses.

    Returns the environment for a subprocess ``workbench`` call that sees it too.
    """
    from workbench.plugins import default_registry

    monkeypatch.syspath_prepend(str(EXAMPLE_SRC))
    monkeypatch.syspath_prepend(str(example_site))
    default_registry.cache_clear()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(example_site), str(EXAMPLE_SRC), env.get("PYTHONPATH", "")])
    yield env
    default_registry.cache_clear()


@pytest.fixture
def workbench_cli(example_plugin: dict[str, str]):
    """Run ``workbench ARGS`` in a subprocess; returns the CompletedProcess."""
    import subprocess

    def run(*args: str, cwd: Path | None = None, env_extra: dict[str, str] | None = None):
        env = dict(example_plugin, **(env_extra or {}))
        return subprocess.run(
            [sys.executable, "-m", "workbench.cli", *args], capture_output=True, text=True,
            cwd=cwd, env=env, timeout=300,
        )

    return run
