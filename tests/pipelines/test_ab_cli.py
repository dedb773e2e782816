"""`workbench ab` end to end: shared nodes once (their timings are one measurement), JSON on stdout."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from workbench.recording import Recording

ROOT = Path(__file__).resolve().parents[2]


def workbench(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "workbench.cli", *args], capture_output=True, text=True, timeout=600)


def test_ab_of_two_backends_shares_the_upstream_and_prints_json(tmp_path: Path) -> None:
    clip = tmp_path / "walk"
    done = workbench("dataset", "render", "--clip", "walk", "--view", "left", "--frames", "20", "--size", "160x120", "--out", str(clip))
    assert done.returncode == 0, done.stderr
    report = tmp_path / "report"
    done = workbench(
        "ab", str(ROOT / "pipelines" / "ragdoll_action.yaml"), str(ROOT / "pipelines" / "ragdoll_action_pymunk.yaml"),
        "--input", str(clip), "--report", str(report), "--json",
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)  # nothing but the JSON on stdout
    assert [r["label"] for r in result["runs"]] == ["ragdoll_action", "ragdoll_action_pymunk"]
    assert "shared by 2" in done.stderr
    assert (report / "index.html").exists() and list(report.glob("*.png"))
    bullet = Recording(report / "runs" / "ragdoll_action.mcap")
    planar = Recording(report / "runs" / "ragdoll_action_pymunk.mcap")
    timings = [[m.seconds for _, _, m in r.messages(["/hints/_timing"])] for r in (bullet, planar)]
    assert len(timings[0]) == 20 and timings[0] == timings[1]  # one execution, recorded in both
    ragdoll = [[m.seconds for _, _, m in r.messages(["/ragdoll/_timing"])] for r in (bullet, planar)]
    assert ragdoll[0] != ragdoll[1]
