"""Accuracy of paper 000's upper-body pipelines on the held-out rendered clips; prints JSON.

For every clip × view × framing, the clip is rendered by ``workbench dataset render`` into a
temporary directory (or read from ``--clips-dir/<clip>_<view>_<framing>`` when it is there), each
pipeline is run on it with ``workbench run --record`` and scored with ``workbench compare --json``
against the rendered truth. Reported per run: the frame error rate over the four arm joints (a
frame is wrong when any of ``elbow_l, elbow_r, wrist_l, wrist_r`` is farther than 0.5 × the truth
upper arm from the truth, DESIGN §2), the same with gross errors only (farther than one upper
arm: the errors paper 000's ~12% counts), their mean PCK, and the MPJPE of ``lift.taylor`` (body
heights, after similarity alignment). Clips are held out from training (``punch``, ``dance_a``,
``dance_b``); nothing here feeds back into the priors or the calibration.

Run: ``.venv/bin/python benchmarks/upper_body_accuracy.py [--clips punch dance_b] [--views front
left right] [--framings upper full] [--pipelines single multiframe single_uniform
multiframe_uniform] [--frames 60] [--clips-dir DIR] [--set NODE.PARAM=VALUE]...``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORKBENCH = str(Path(sys.executable).parent / "workbench")
HELD_OUT = ("punch", "dance_a", "dance_b")


def render(clip: str, view: str, framing: str, frames: int, out: Path) -> Path:
    if not (out / "truth.mcap").is_file():
        subprocess.run(
            [WORKBENCH, "dataset", "render", "--clip", clip, "--view", view, "--frames", str(frames),
             "--size", "320x240", "--framing", framing, "--out", str(out)],
            check=True, capture_output=True,
        )
    return out


def score(run: Path) -> dict[str, float | None]:
    """The arm joints' frame error rate and PCK of the run's final 2D pose, and the lift's MPJPE."""
    report = json.loads(subprocess.run(
        [WORKBENCH, "compare", str(run), "--json"], check=True, capture_output=True, text=True
    ).stdout)
    scores = report["runs"][0]["scores"]
    pose2d = {s["topic"]: s for s in scores if s["metric"] == "pose2d"}
    # The pipeline's answer is the shoulder-refined pose when there is one, else the inference's.
    final = pose2d.get("/arms/pose2d") or pose2d.get("/pose/pose2d")
    out: dict[str, float | None] = {"frame_error_rate": None, "gross_frame_error_rate": None,
                                    "pck_arms": None, "mpjpe": None}
    if final is not None:
        # compare evaluates the arm joints: its frame error rate and PCK are over those four.
        out["frame_error_rate"] = final["summary"]["frame_error_rate"]
        out["gross_frame_error_rate"] = final["summary"]["gross_frame_error_rate"]
        out["pck_arms"] = final["summary"]["pck"]
    for s in scores:
        if s["metric"] == "pose3d":
            out["mpjpe"] = s["summary"].get("mpjpe")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="+", default=list(HELD_OUT), choices=HELD_OUT)
    parser.add_argument("--views", nargs="+", default=["front", "left", "right"])
    parser.add_argument("--framings", nargs="+", default=["upper", "full"], choices=("upper", "full"))
    parser.add_argument("--pipelines", nargs="+",
                        default=["single", "multiframe", "single_uniform", "multiframe_uniform"])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--clips-dir", type=Path, help="reuse renders in DIR/<clip>_<view>_<framing>/")
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                        help="passed to every `workbench run` (e.g. pose.priors for an A/B)")
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory() as scratch:
        clips_dir = args.clips_dir or Path(scratch)
        for clip in args.clips:
            for view in args.views:
                for framing in args.framings:
                    folder = render(clip, view, framing, args.frames,
                                    clips_dir / f"{clip}_{view}_{framing}")
                    for pipeline in args.pipelines:
                        spec = ROOT / "pipelines" / f"upper_body_{pipeline}.yaml"
                        record = Path(scratch) / f"{clip}_{view}_{framing}_{pipeline}.mcap"
                        command = [WORKBENCH, "run", str(spec), "--input", str(folder),
                                   "--record", str(record)]
                        for setting in args.set:
                            command += ["--set", setting]
                        subprocess.run(command, check=True, capture_output=True)
                        row = {"clip": clip, "view": view, "framing": framing, "pipeline": pipeline,
                               **score(record)}
                        results.append(row)
                        print(json.dumps(row), file=sys.stderr)
    print(json.dumps({"frames": args.frames, "set": args.set, "results": results}, indent=2))


if __name__ == "__main__":
    main()
