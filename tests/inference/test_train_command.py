"""`workbench train priors` on small recordings: truth alone, and truth + a run's candidates."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from plugins.inference.commands import TrainCommand
from plugins.inference.priors import ArmPriors
from plugins.messages import (
    Camera,
    Candidates,
    Joint2D,
    Joint3D,
    JointCandidates,
    Mask,
    Person2D,
    Person3D,
    Pose2D,
    Pose3D,
    ViewLabel,
)
from tests.inference.synthetic import SHOULDERS, draw_energy, grid_candidates, random_pose
from workbench import InputError
from workbench.recording import Recorder

FOCAL, DEPTH, WIDTH_M = 400.0, 4.0, 0.4  # shoulders 0.4 m apart at 4 m: 40 px, as drawn


def write_truth(path, clip, poses, view="front"):
    camera = Camera(width=320, height=240, fx=FOCAL, fy=FOCAL, cx=160, cy=120,
                    rotation=np.eye(3), translation=np.zeros(3))
    with Recorder(path, metadata={"dataset": {"clip": clip}}) as recorder:
        for frame, pose in enumerate(poses):
            t = frame * 33_000_000
            joints2d = {k: Joint2D(x=float(v[0]), y=float(v[1])) for k, v in pose.items()}
            joints3d = {f"shoulder_{s}": Joint3D(x=(SHOULDERS[s][0] - 160) / FOCAL * DEPTH,
                                                 y=(SHOULDERS[s][1] - 120) / FOCAL * DEPTH, z=DEPTH)
                        for s in "lr"}
            recorder.write("/truth/pose2d", Pose2D(frame=frame, people=[Person2D(joints=joints2d)]), t)
            recorder.write("/truth/pose3d", Pose3D(frame=frame, people=[Person3D(joints=joints3d)]), t)
            recorder.write("/truth/camera", camera.model_copy(update={"frame": frame}), t)
            recorder.write("/truth/view", ViewLabel(frame=frame, view=view), t)


def write_run(path, poses, step=10):
    points = grid_candidates(step).astype(np.float32)
    with Recorder(path) as recorder:
        for frame, pose in enumerate(poses):
            joints = {name: JointCandidates(points=points, scores=np.ones(len(points)))
                      for name in ("elbow_l", "elbow_r", "wrist_l", "wrist_r")}
            for s in "lr":
                joints[f"shoulder_{s}"] = JointCandidates(points=SHOULDERS[s][None], scores=[1.0])
            t = frame * 33_000_000
            recorder.write("/candidates/candidates",
                           Candidates(frame=frame, strategy="uniform", joints=joints), t)
            recorder.write("/energy/energy", Mask(frame=frame, mask=draw_energy(pose)), t)


def run_command(argv):
    command = TrainCommand()
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    return command.run(parser.parse_args(argv))


@pytest.fixture
def poses():
    rng = np.random.default_rng(0)
    return [random_pose(rng) for _ in range(6)]


def test_truth_method_writes_a_table_file(tmp_path, poses, capsys):
    write_truth(tmp_path / "truth.mcap", "walk", poses)
    out = tmp_path / "front.npz"
    assert run_command(["priors", "--truth", str(tmp_path / "truth.mcap"), "--view", "front",
                        "--method", "truth", "--out", str(out)]) == 0
    priors = ArmPriors.load(out)
    assert (priors.view, priors.method, priors.training_clips) == ("front", "truth", ["walk"])
    assert priors.details["frames"] == len(poses)
    assert '"frames": 6' in capsys.readouterr().out


def test_feedback_method_labels_the_recorded_candidates(tmp_path, poses):
    write_truth(tmp_path / "truth.mcap", "run", poses)
    write_run(tmp_path / "run.mcap", poses)
    out = tmp_path / "front.npz"
    assert run_command(["priors", "--truth", str(tmp_path / "truth.mcap"), "--runs",
                        str(tmp_path / "run.mcap"), "--view", "front", "--method", "feedback",
                        "--epochs", "2", "--out", str(out)]) == 0
    priors = ArmPriors.load(out)
    assert priors.method == "feedback" and priors.details["frames"] == len(poses)
    assert len(priors.details["invalid_pairs_per_epoch"]) == 2


def test_held_out_clips_and_other_views_are_refused(tmp_path, poses):
    write_truth(tmp_path / "punch.mcap", "punch", poses)
    with pytest.raises(InputError, match="punch"):
        run_command(["priors", "--truth", str(tmp_path / "punch.mcap"), "--view", "front",
                     "--out", str(tmp_path / "x.npz")])
    write_truth(tmp_path / "walk.mcap", "walk", poses, view="left")
    with pytest.raises(InputError, match="no frame of view 'front'"):
        run_command(["priors", "--truth", str(tmp_path / "walk.mcap"), "--view", "front",
                     "--out", str(tmp_path / "x.npz")])
    with pytest.raises(InputError, match="--runs"):
        run_command(["priors", "--truth", str(tmp_path / "walk.mcap"), "--view", "left",
                     "--method", "feedback", "--out", str(tmp_path / "x.npz")])


def test_truth_pairs_with_runs_are_normalised_by_the_recorded_girdle_and_calibrated(tmp_path, poses):
    write_truth(tmp_path / "truth.mcap", "walk", poses)
    write_run(tmp_path / "run.mcap", poses, step=20)
    out = tmp_path / "front.npz"
    assert run_command(["priors", "--truth", str(tmp_path / "truth.mcap"), "--runs",
                        str(tmp_path / "run.mcap"), "--view", "front", "--calibrate",
                        "--limb-width", "0.2", "0.3", "--out", str(out)]) == 0
    details = ArmPriors.load(out).details
    assert details["person_frame"] == "girdle" and details["frames"] == len(poses)
    assert [fit["limb_width"] for fit in details["calibration"]] == [0.2, 0.3]
    chosen = max(details["calibration"], key=lambda fit: fit["log_likelihood"])
    assert details["evidence"]["logistic_scale"] == chosen["logistic_scale"]
    assert details["evidence"]["limb_width"] == chosen["limb_width"]
    with pytest.raises(InputError, match="--runs"):
        run_command(["priors", "--truth", str(tmp_path / "truth.mcap"), "--view", "front",
                     "--calibrate", "--out", str(out)])
