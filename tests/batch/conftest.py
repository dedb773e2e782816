"""The batch tests' plugin (tests/batch/plugin) made discoverable here and in worker processes.

Worker processes — a process pool's or a Dask LocalCluster's, both spawned — see only what the
environment tells them, so the fixture puts the plugin on PYTHONPATH (with a dist-info carrying
its entry point, as ``pip install`` would) and loads only it (WORKBENCH_PLUGINS), which also keeps
worker start-up fast.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.entry_points import write_dist_info

PLUGIN_SRC = Path(__file__).resolve().parent / "plugin"


@pytest.fixture(scope="module")
def batch_plugin(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """Set os.environ and sys.path for the module's tests; returns the environment."""
    from workbench.plugins import default_registry

    site = tmp_path_factory.mktemp("batch-site")
    write_dist_info(site, "workbench-batchtest", "0.1.0", "batchtest", "workbench_batchtest")
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(PLUGIN_SRC))
        patch.syspath_prepend(str(site))
        paths = [str(site), str(PLUGIN_SRC), os.environ.get("PYTHONPATH", "")]
        patch.setenv("PYTHONPATH", os.pathsep.join(p for p in paths if p))
        patch.setenv("WORKBENCH_PLUGINS", "batchtest")
        default_registry.cache_clear()
        yield dict(os.environ)
    default_registry.cache_clear()
