"""One parameter of the multi-frame pipeline swept over the training clips; prints JSON.

For each value, ``pipelines/upper_body_multiframe.yaml`` (detected candidates) runs with ``--set
PARAM=VALUE`` on every clip × view, rendered as ``candidate_recall`` renders them (or read from
``--clips-dir``), and is scored by ``workbench compare`` as ``upper_body_accuracy`` scores it:
the arm joints' frame error rate, its gross errors only (more than an upper arm off) and PCK,
averaged over all renders and over the moving-arm clips (walk, run, jump, kick, spin, spinkick).
Training clips only by default, so that a value chosen here never saw the held-out clips.

Run: ``.venv/bin/python benchmarks/multiframe_params.py --param pose.temporal_sigma --values 0.1
0.25 0.4 [--clips walk run ...] [--views front left right] [--frames 60] [--clips-dir DIR]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from candidate_recall import clip_directory
from upper_body_accuracy import ROOT, WORKBENCH, score

from plugins.inference.priors import TRAINING_CLIPS

MOVING_ARMS = ("walk", "run", "jump", "kick", "spin", "spinkick")


def means(rows: list[dict]) -> dict[str, float | None]:
    keys = ("frame_error_rate", "gross_frame_error_rate", "pck_arms")
    return {key: round(float(np.mean([r[key] for r in rows])), 4) if rows else None for key in keys}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--param", required=True, help="NODE.PARAM of the pipeline, e.g. pose.window")
    parser.add_argument("--values", nargs="+", required=True)
    parser.add_argument("--clips", nargs="+", default=list(TRAINING_CLIPS))
    parser.add_argument("--views", nargs="+", default=["front", "left", "right"])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--clips-dir", type=Path, help="reuse <clip>_<view>/ renders found here")
    args = parser.parse_args()
    spec = ROOT / "pipelines" / "upper_body_multiframe.yaml"
    report: dict[str, object] = {"param": args.param, "clips": args.clips, "views": args.views}
    with tempfile.TemporaryDirectory() as scratch:
        folders = {(clip, view): clip_directory(Path(scratch), args.clips_dir, clip, view, args.frames,
                                                (320, 240))
                   for clip in args.clips for view in args.views}
        for value in args.values:
            rows = []
            for (clip, view), folder in folders.items():
                record = Path(scratch) / f"{clip}_{view}_{value}.mcap"
                subprocess.run([WORKBENCH, "run", str(spec), "--input", str(folder), "--record",
                                str(record), "--set", f"{args.param}={value}"],
                               check=True, capture_output=True)
                rows.append({"clip": clip, "view": view, **score(record)})
                print(json.dumps({"value": value, **rows[-1]}), file=sys.stderr)
            report[value] = {"all": means(rows),
                             "moving_arms": means([r for r in rows if r["clip"] in MOVING_ARMS])}
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
