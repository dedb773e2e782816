"""The HTML report: self-contained, every section present, and it renders in a headless browser."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from plugins.messages import Action, Frame, PersonAction
from plugins.metrics import ActionAccuracy, Pose2DAccuracy, Speed
from tests.compare.recorded import pose, timings, write_recording
from workbench.compare import compare
from workbench.report import write_report

FRAMES = 30
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)


def skeleton(frame: int, wobble: float = 0.0, seed: int = 0) -> dict[str, tuple[float, float]]:
    """A person waving its left arm; ``wobble`` adds that many pixels of noise."""
    rng = np.random.default_rng(seed * 1000 + frame)
    angle = np.radians(60 * np.sin(frame / 5))
    joints = {
        "head": (160, 50), "neck": (160, 80), "shoulder_l": (190, 85), "shoulder_r": (130, 85),
        "elbow_l": (190 + 35 * np.cos(angle), 85 - 35 * np.sin(angle)), "elbow_r": (125, 125),
        "pelvis": (160, 160), "hip_l": (175, 160), "hip_r": (145, 160), "knee_l": (178, 200),
        "knee_r": (142, 200), "ankle_l": (180, 235), "ankle_r": (140, 235),
    }
    ex, ey = joints["elbow_l"]
    joints["wrist_l"] = (ex + 30 * np.cos(2 * angle), ey - 30 * np.sin(2 * angle))
    joints["wrist_r"] = (122, 160)
    return {n: (x + wobble * rng.normal(), y + wobble * rng.normal()) for n, (x, y) in joints.items()}


def video_frame(frame: int) -> Frame:
    image = np.full((240, 320, 3), (70, 90, 110), np.uint8)
    cv2.rectangle(image, (0, 200), (320, 240), (60, 70, 60), -1)
    cv2.putText(image, f"{frame}", (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (220, 220, 220), 2)
    return Frame(frame=frame, image=image)


def labels(frames: int, switch: int) -> list[str]:
    return ["wave" if f < switch else "walk" for f in range(frames)]


def write_runs(tmp_path: Path) -> tuple[list[Path], Path]:
    truth = write_recording(tmp_path / "truth.mcap", {
        "/truth/pose2d": [pose(f, skeleton(f)) for f in range(FRAMES)],
        "/truth/action": [Action(frame=f, people=[PersonAction(label=lab)]) for f, lab in enumerate(labels(FRAMES, 20))],
    })
    paths = []
    for n, (sigma, wobble, switch) in enumerate([(1.0, 4.0, 24), (2.0, 9.0, 17), (4.0, 15.0, 30)]):
        paths.append(write_recording(tmp_path / f"sigma{sigma:g}.mcap", {
            "/source/image": [video_frame(f) for f in range(FRAMES)],
            "/infer/pose2d": [pose(f, skeleton(f, wobble, seed=n)) for f in range(FRAMES)],
            "/act/action": [Action(frame=f, people=[PersonAction(label=lab)]) for f, lab in enumerate(labels(FRAMES, switch))],
            "/source/_timing": timings("source", 0.002, range(FRAMES)),
            "/infer/_timing": timings("infer", 0.01 * sigma, range(FRAMES)),
        }, {"truth": str(truth), "spec_name": "paper000", "sweep": json.dumps({"infer.sigma": sigma})}))
    return paths, truth


@pytest.fixture(scope="module")
def index(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One report, of three runs of a sweep over ``infer.sigma``, shared by the tests below."""
    folder = tmp_path_factory.mktemp("report")
    paths, _ = write_runs(folder)
    return write_report(compare(paths, metrics=[Pose2DAccuracy(), ActionAccuracy(), Speed()]), folder / "report")


def test_report_is_self_contained_with_every_section(index):
    page = index.read_text()
    for heading in ("Runs", "Metrics", "Per frame, all runs on one time axis", "Curves", "Timelines",
                    "2D joints: frames to look at", "Sweep"):
        assert f"<h2>{heading}</h2>" in page
    images = re.findall(r'<img src="([^"]+)"', page)
    assert images and all((index.parent / image).is_file() for image in images)
    assert sum(image.startswith("overlay-") for image in images) >= 3
    assert "http://" not in page and "https://" not in page and "<script" not in page


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")
def test_report_renders_in_headless_chromium(index, tmp_path):
    screenshot = tmp_path / "report.png"
    assert CHROMIUM is not None
    subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
         f"--screenshot={screenshot}", "--window-size=1280,2000", index.as_uri()],
        check=True, capture_output=True, timeout=120,
    )

    shot = cv2.imread(str(screenshot))
    assert shot is not None and shot.shape[:2] == (2000, 1280)
    # The dark header band is drawn, and the page is not one flat colour (plots rendered).
    assert shot[20, 640].mean() < 80
    assert shot.std() > 30
