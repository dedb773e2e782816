"""Entry-point metadata for test plugins: what `pip install` of a plugin package would leave."""

from __future__ import annotations

from pathlib import Path


def write_dist_info(site: Path, distribution: str, version: str, entry: str, module: str) -> None:
    """A ``.dist-info`` under ``site`` declaring ``entry = module`` in ``workbench.plugins``."""
    dist = site / f"{distribution.replace('-', '_')}-{version}.dist-info"
    dist.mkdir(parents=True, exist_ok=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {distribution}\nVersion: {version}\n")
    (dist / "entry_points.txt").write_text(f"[workbench.plugins]\n{entry} = {module}\n")
    (dist / "top_level.txt").write_text(f"{module}\n")
