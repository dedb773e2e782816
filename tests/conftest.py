"""Shared fixtures: the example third-party plugin made discoverable through real metadata."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_SRC = ROOT / "tests" / "thirdparty_plugin" / "src"
SHARED_DATA = ROOT.parent / "shared" / "data"


def _write_dist_info(site: Path) -> None:
    """What `pip install` of tests/thirdparty_plugin would leave: a dist-info with entry points."""
    dist = site / "workbench_example-0.3.1.dist-info"
    dist.mkdir(parents=True, exist_ok=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: workbench-example\nVersion: 0.3.1\n")
    (dist / "entry_points.txt").write_text("[workbench.plugins]\nexample = workbench_example\n")
    (dist / "top_level.txt").write_text("workbench_example\n")


@pytest.fixture(scope="session")
def example_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    site = tmp_path_factory.mktemp("site")
    _write_dist_info(site)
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
