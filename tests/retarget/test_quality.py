"""retarget.quality on hand-made runs whose figures are known."""

from __future__ import annotations

import json

import numpy as np

from hoap2_description import JOINT_NAMES, LOWER_LIMITS, home_pose
from hoap2_description.fileio import software_versions, software_versions_line
from retarget.ik import IKSolution
from retarget.quality import assess

RATE = 100.0
T = 200


def _run(residuals_human=None, **changes):
    """A 2 s run: two targets (one lower-body), both feet in stance for the first half."""
    arrays = {
        "q": np.tile(home_pose(), (T, 1)),
        "stance": np.zeros((T, 2), bool),
        "sole_positions": np.zeros((T, 2, 3)),
        "corner_heights": np.zeros((T, 2, 4)),
        "iterations": np.full(T, 3),
        "held": np.zeros(T, bool),
    }
    arrays["stance"][: T // 2] = True
    arrays.update(changes)
    solution = IKSolution(JOINT_NAMES, base_pose=np.zeros((T, 7)), residuals=np.zeros((T, 2)),
                          robot_points=np.zeros((T, 2, 3)), free_joints=JOINT_NAMES, **arrays)
    if residuals_human is None:
        residuals_human = np.full((T, 2), 0.01)
    return assess(solution, residuals_human, np.array([True, False]), ("knee", "wrist"), RATE,
                  "clip.c3d", ["a marker set note"])


def test_marker_errors_in_millimetres_and_the_good_data_verdict():
    residuals = np.full((T, 2), 0.01)
    residuals[5, 0] = 0.05
    residuals[:10, 1] = np.nan
    report = _run(residuals_human=residuals)
    knee, wrist = report.markers
    assert np.isclose(knee.max_mm, 50.0)
    assert np.isclose(knee.rms_mm, 1e3 * np.sqrt((199 * 0.01**2 + 0.05**2) / 200))
    assert np.isclose(wrist.seen, 0.95) and np.isclose(wrist.rms_mm, 10.0)
    assert report.lower_body_max_mm == knee.max_mm
    assert not report.good_fit  # max 50 mm > 40 mm
    assert _run().good_fit


def test_sliding_penetration_and_limit_contacts():
    soles = np.zeros((T, 2, 3))
    soles[:, 0, 0] = np.arange(T) * 0.002 / RATE  # left sole creeps at 2 mm/s
    corners = np.zeros((T, 2, 4))
    corners[150, 1, 2] = -0.0015
    q = np.tile(home_pose(), (T, 1))
    knee = JOINT_NAMES.index("left_knee")
    q[40:45, knee] = LOWER_LIMITS[knee]
    report = _run(sole_positions=soles, corner_heights=corners, q=q)
    assert np.isclose(report.stance_sliding_mm_s["left"], 2.0)
    assert report.stance_sliding_mm_s["right"] == 0.0
    assert np.isclose(report.floor_penetration_mm, 1.5)
    assert report.joint_limit_contacts == {"left_knee": 5}
    assert "left_knee" in report.speed_limit_contacts  # a jump to the limit in one frame


def test_swing_knee_peaks_and_jerk():
    q = np.tile(home_pose(), (T, 1))
    knee = JOINT_NAMES.index("right_knee")
    stance = np.ones((T, 2), bool)
    stance[60:100, 1] = False  # one complete right swing
    stance[180:, 1] = False  # and one cut off by the end of the clip
    q[60:100, knee] = np.radians(55) * np.sin(np.linspace(0, np.pi, 40))
    report = _run(q=q, stance=stance)
    assert np.isclose(report.swing_knee_deg["right"][0], 55, atol=0.5)
    assert len(report.swing_knee_deg["right"]) == 1
    assert report.swing_knee_deg["left"] == []
    assert report.jerk_max > 0 and _run().jerk_rms == 0.0


def test_table_and_dict():
    report = _run()
    text = report.table()
    assert "clip.c3d" in text and "knee" in text and "floor penetration" in text
    assert json.loads(json.dumps(report.to_dict()))["markers"][0]["name"] == "knee"
    assert report.to_dict()["software_versions"] == software_versions()
    assert text.splitlines()[-1] == "  " + software_versions_line()


def test_given_issues_come_first_then_the_held_frames():
    held = np.zeros(T, bool)
    held[:3] = True
    report = _run(held=held)
    assert report.issues == ["a marker set note",
                             "3 frame(s) without any valid target: the previous pose is held"]
    assert report.held_frames == 3 and _run().issues == ["a marker set note"]
