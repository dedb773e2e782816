"""``compare`` on recordings of 5 hand-made frames: every number below is worked out by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from plugins.messages import (
    Action,
    Candidates,
    Joint3D,
    JointCandidates,
    Person3D,
    PersonAction,
    Pose3D,
)
from plugins.metrics import ActionAccuracy, CandidateRecall, Pose2DAccuracy, Pose3DError, Speed
from tests.compare.recorded import pose, timings
from workbench import InputError
from workbench.compare import Metric, Score, compare, load_metrics, run_compare_cli

# Left upper arm 20 px (a joint on the left is right within 10 px), right upper arm 10 px (5 px).
TRUTH = {
    "shoulder_l": (0.0, 0.0), "elbow_l": (0.0, 20.0), "wrist_l": (0.0, 40.0),
    "shoulder_r": (40.0, 0.0), "elbow_r": (40.0, 10.0), "wrist_r": (40.0, 20.0),
}
METRICS = [Pose2DAccuracy(), Pose3DError(), ActionAccuracy(), Speed()]


def moved(frame: int, **offsets: tuple[float, float]) -> dict[str, tuple[float, float]]:
    """The truth of ``frame`` (it walks 100 px right per frame) with some joints moved or dropped."""
    joints = {}
    for name, (x, y) in TRUTH.items():
        dx, dy = offsets.get(name, (0.0, 0.0))
        if not np.isnan(dx):
            joints[name] = (x + 100.0 * frame + dx, y + dy)
    return joints


def truth_pose(frame: int):
    return pose(frame, moved(frame))


GONE = (float("nan"), 0.0)

# frame 0 exact; 1: elbow_l 9 px off (right), wrist_r 6 px off (wrong);
# 2: wrist_l missing (wrong); 3: elbow_r 4 px off (right), wrist_l 12 px off (wrong); 4 exact.
RUN_A = [
    pose(0, moved(0)),
    pose(1, moved(1, elbow_l=(9.0, 0.0), wrist_r=(0.0, 6.0))),
    pose(2, moved(2, wrist_l=GONE)),
    pose(3, moved(3, elbow_r=(-4.0, 0.0), wrist_l=(12.0, 0.0))),
    pose(4, moved(4)),
]


@pytest.fixture
def truth(recordings):
    return recordings("truth.mcap", {"/truth/pose2d": [truth_pose(f) for f in range(5)]})


def test_pck_and_frame_error_rate_equal_the_hand_count(recordings, truth):
    run = recordings("a.mcap", {"/infer/pose2d": RUN_A}, {"truth": str(truth)})

    result = json.loads(compare([run], metrics=METRICS).to_json())

    summary = result["runs"][0]["scores"][0]["summary"]
    assert result["runs"][0]["truth"] == str(truth)  # found from the run's metadata
    assert summary["frame_error_rate"] == pytest.approx(3 / 5)
    assert summary["pck.elbow_l"] == pytest.approx(5 / 5)
    assert summary["pck.elbow_r"] == pytest.approx(5 / 5)
    assert summary["pck.wrist_l"] == pytest.approx(3 / 5)
    assert summary["pck.wrist_r"] == pytest.approx(4 / 5)
    assert summary["pck"] == pytest.approx(17 / 20)
    per_frame = result["runs"][0]["scores"][0]["per_frame"]["wrong_joints"]["values"]
    assert per_frame == pytest.approx([0, 1 / 4, 1 / 4, 1 / 4, 0])


def test_pck_curve_counts_joints_within_each_threshold(recordings, truth):
    run = recordings("a.mcap", {"/infer/pose2d": RUN_A})

    score = compare([run], truth, metrics=[Pose2DAccuracy()]).runs[0].scores[0]

    curve = dict(zip(score.curves["pck_threshold"].x.tolist(), score.curves["pck_threshold"].y, strict=True))
    # Errors in upper-arm lengths of the 20 evaluated joints: 16 × 0, 9/20, 6/10, 4/10, 12/20, one missing.
    assert curve[0.0] == pytest.approx(15 / 20)
    assert curve[0.4] == pytest.approx(16 / 20)
    assert curve[0.45] == pytest.approx(17 / 20)
    assert curve[0.6] == pytest.approx(19 / 20)
    assert curve[1.0] == pytest.approx(19 / 20)


def test_frame_error_rate_against_the_threshold_and_the_gross_errors_of_the_paper(recordings, truth):
    run = recordings("a.mcap", {"/infer/pose2d": RUN_A})

    score = compare([run], truth, metrics=[Pose2DAccuracy()]).runs[0].scores[0]

    curve = score.curves["frame_error_threshold"]
    rates = dict(zip(curve.x.tolist(), curve.y, strict=True))
    # Worst evaluated joint per frame: 0, 0.6, missing, 0.6, 0 upper arms.
    assert rates[0.0] == pytest.approx(3 / 5)
    assert rates[0.5] == pytest.approx(score.summary["frame_error_rate"]) == pytest.approx(3 / 5)
    assert rates[0.55] == pytest.approx(3 / 5)
    assert rates[0.6] == pytest.approx(1 / 5)
    assert rates[1.0] == pytest.approx(1 / 5)
    # Only the missing wrist of frame 2 is more than an upper arm off.
    assert score.summary["gross_frame_error_rate"] == pytest.approx(1 / 5)


def test_a_dropped_frame_is_aligned_by_index_and_counts_as_wrong(recordings, truth):
    exact_but_frame_2 = [truth_pose(f) for f in range(5) if f != 2]
    run = recordings("b.mcap", {
        "/infer/pose2d": exact_but_frame_2,
        "/infer/_timing": timings("infer", 0.1, range(5)),  # the run did process frame 2
    })

    summary = compare([run], truth, metrics=METRICS).runs[0].score("pose2d", "/infer/pose2d").summary

    # Lined up by position, frames 3 and 4 would meet the truth of 2 and 3, 100 px away.
    assert summary["frame_error_rate"] == pytest.approx(1 / 5)
    assert summary["pck.wrist_l"] == pytest.approx(4 / 5)


def test_a_run_that_stopped_early_is_scored_on_its_own_frames(recordings, truth):
    run = recordings("c.mcap", {"/infer/pose2d": [truth_pose(f) for f in range(3)]})

    summary = compare([run], truth, metrics=METRICS).runs[0].score("pose2d", "/infer/pose2d").summary

    assert summary["frames"] == 3
    assert summary["frame_error_rate"] == 0.0


def test_a_truth_shorter_than_the_run_is_an_error_naming_both(recordings):
    short = recordings("short.mcap", {"/truth/pose2d": [truth_pose(f) for f in range(3)]})
    run = recordings("run.mcap", {"/infer/pose2d": RUN_A})

    with pytest.raises(InputError) as error:
        compare([run], short, metrics=METRICS)

    message = str(error.value)
    assert str(short) in message and str(run) in message
    assert "3 frames" in message and "5" in message


def test_two_runs_side_by_side_mark_the_better_value(recordings, truth):
    a = recordings("a.mcap", {"/infer/pose2d": RUN_A})
    b = recordings("b.mcap", {"/infer/pose2d": [truth_pose(f) for f in range(5)]})

    table = compare([a, b], truth, metrics=METRICS).table()

    row = next(line for line in table.splitlines() if "frame_error_rate" in line)
    assert row.split()[-3:] == ["60.0%", "0.0%", "*"]
    assert table.splitlines()[0].split()[-2:] == ["a", "b"]


def test_speed_per_node_and_end_to_end(recordings):
    run = recordings("run.mcap", {
        "/source/_timing": timings("source", 0.05, range(4)),
        "/infer/_timing": timings("infer", 0.2, range(4)),
    })

    summary = compare([run], metrics=METRICS).runs[0].score("speed", "").summary

    assert summary["fps.source"] == pytest.approx(20.0)
    assert summary["fps.infer"] == pytest.approx(5.0)
    assert summary["fps"] == pytest.approx(4 / 1.0)


def test_action_accuracy_and_confusion_matrix(recordings):
    def action(frame, label, pid=0):
        return Action(frame=frame, people=[] if label is None else [PersonAction(id=pid, label=label)])

    truth = recordings("truth.mcap", {
        "/truth/action": [action(f, lab) for f, lab in enumerate(["walk", "walk", "walk", "run", "run"])]
    })
    # The recogniser numbers its one person 7: still paired with the truth's only person.
    run = recordings("run.mcap", {
        "/act/action": [action(f, lab, pid=7) for f, lab in enumerate(["walk", "run", "walk", "run", None])]
    })

    score = compare([run], truth, metrics=METRICS).runs[0].score("action", "/act/action")

    assert score.summary["accuracy"] == pytest.approx(3 / 5)
    confusion = score.details["confusion"]["0"]
    assert confusion["truth"] == ["run", "walk"]
    assert confusion["predicted"] == ["run", "walk", "(none)"]
    assert confusion["counts"].tolist() == [[1, 0, 1], [1, 2, 0]]
    assert list(score.tracks["person 0"].labels) == ["walk", "run", "walk", "run", None]


def test_mpjpe_after_similarity_alignment_in_body_heights(recordings):
    # Four joints on a cross 2 m wide (no head-to-ankle chain, so the height is the extent: 2 m).
    cross = {"hip_l": (1, 0, 0), "hip_r": (-1, 0, 0), "head": (0, 1, 0), "pelvis": (0, -1, 0)}

    def pose3d(frame, joints, frame_id="world"):
        return Pose3D(frame=frame, frame_id=frame_id, people=[Person3D(
            joints={n: Joint3D(x=x, y=y, z=z) for n, (x, y, z) in joints.items()})])

    # The prediction stretches x by 2, then is turned 90° about z, scaled by 3 and moved:
    # alignment undoes all but the stretch, leaving 0.3 m (see test_metrics) = 0.15 body heights.
    turned = {n: (-3 * y + 5, 3 * 2 * x, 3 * z - 1) for n, (x, y, z) in cross.items()}
    truth = recordings("truth.mcap", {"/truth/pose3d": [pose3d(f, cross) for f in range(2)]})
    run = recordings("run.mcap", {"/lift/pose3d": [pose3d(f, turned, "camera") for f in range(2)]})

    score = compare([run], truth, metrics=METRICS).runs[0].score("pose3d", "/lift/pose3d")

    assert score.summary["mpjpe"] == pytest.approx(0.15)
    assert score.summary["coverage"] == 1.0


def test_json_has_no_nan(recordings, truth):
    run = recordings("a.mcap", {"/infer/pose2d": RUN_A})

    text = compare([run], truth, metrics=METRICS).to_json()

    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text)["runs"][0]["scores"][0]["per_frame"]["error"]["values"][0] == 0.0


def test_the_built_in_metrics_come_through_the_hook():
    names = {metric.name for metric in load_metrics()}

    assert {"pose2d", "candidates", "pose3d", "action", "speed", "bp"} <= names


class FramesSeen(Metric):
    """A third-party metric: how many frames each channel of a type has."""

    name = "frames_seen"
    run_type = "motion.Pose2D"

    def evaluate(self, run, truth, frames):
        return [Score(self.name, topic, summary={"messages": float(len(s))}) for topic, s in run.items()]


def test_a_third_party_metric_is_scored_and_tabled(recordings):
    run = recordings("run.mcap", {"/infer/pose2d": RUN_A, "/refine/pose2d": RUN_A[:2]})

    comparison = compare([run], metrics=[FramesSeen()])

    assert [s.summary["messages"] for s in comparison.runs[0].scores] == [5.0, 2.0]
    row = next(line for line in comparison.table().splitlines() if "/refine/pose2d" in line)
    assert row.split() == ["frames_seen", "/refine/pose2d", "messages", "2"]


def test_the_cli_entry_prints_the_table_and_writes_the_report(recordings, truth, tmp_path, capsys):
    run = recordings("a.mcap", {"/infer/pose2d": RUN_A}, {"truth": str(truth)})

    assert run_compare_cli([run], None, False, tmp_path / "report") == 0

    out = capsys.readouterr().out
    assert "frame_error_rate" in out and "60.0%" in out
    assert (tmp_path / "report" / "index.html").is_file()


def test_candidate_recall_counts_joints_with_a_candidate_in_reach(recordings, truth):
    def candidates(frame, **points):
        return Candidates(frame=frame, strategy="detected", joints={
            name: JointCandidates(points=np.array(p, dtype=np.float32).reshape(-1, 2), scores=np.ones(len(p)))
            for name, p in points.items()
        })

    run = recordings("run.mcap", {"/cands/candidates": [
        # elbow_l 9 px off (in reach of 10), wrist_r 4 px off (in reach of 5): both found.
        candidates(0, elbow_l=[(0, 29)], wrist_r=[(40, 26), (40, 24)]),
        # elbow_l 11 px off, wrist_r without candidates: both missed.
        candidates(1, elbow_l=[(100, 31)], wrist_r=[]),
    ]})

    score = compare([run], truth, metrics=[CandidateRecall()]).runs[0].scores[0]

    assert score.summary["recall.elbow_l"] == 0.5
    assert score.summary["recall.wrist_r"] == 0.5
    assert score.summary["candidates_per_joint"] == pytest.approx(4 / 4)
