"""retarget.quality on hand-made runs whose figures are known, and the plausibility gate's rules
one by one (the gate on real recordings: test_pipeline.py and test_cli.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hoap2_description import JOINT_NAMES, LOWER_LIMITS, UPPER_LIMITS, home_pose
from hoap2_description.fileio import software_versions, software_versions_line
from retarget.ik import IKSolution
from retarget.quality import (
    MAX_PLAUSIBLE_LOWER_BODY_RMS_MM,
    OVERRIDE,
    Verdict,
    assess,
    plausibility,
)

RATE = 100.0
T = 200


def _run(residuals_human=None, names=("knee", "wrist"), robot_points=None, **changes):
    """A 2 s run: two targets (the first on a leg), both feet in stance for the first half."""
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
    k = len(names)
    lower_body = np.arange(k) < k - 1  # the last target is on the arm
    solution = IKSolution(JOINT_NAMES, base_pose=np.zeros((T, 7)), residuals=np.zeros((T, k)),
                          robot_points=np.zeros((T, k, 3)) if robot_points is None
                          else robot_points, free_joints=JOINT_NAMES, **arrays)
    if residuals_human is None:
        residuals_human = np.full((T, k), 0.01)
    return assess(solution, residuals_human, lower_body, names, RATE, "clip.c3d",
                  ["a marker set note"])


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
    assert report.joint_limit_contacts == {"left_knee": 5 / T}  # shares of the frames
    # a jump to the limit and back: 2 of the T - 1 frame-to-frame steps
    assert report.speed_limit_contacts["left_knee"] == pytest.approx(2 / (T - 1))
    assert "left_knee 2.5% of the frames" in report.table()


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
    figures = json.loads(json.dumps(report.to_dict()))
    assert figures["markers"][0]["name"] == "knee"
    assert figures["verdict"] == {"plausible": True, "reasons": []}
    assert figures["software_versions"] == software_versions()
    assert text.splitlines()[-1] == "  " + software_versions_line()
    assert "verdict: plausible" in text


def test_a_good_run_is_plausible():
    verdict = _run().verdict
    assert verdict == Verdict() and verdict.plausible and verdict.summary() == "plausible"


def test_no_leg_target_tracked_is_implausible():
    residuals = np.full((T, 2), 0.01)
    residuals[:, 0] = np.nan  # the knee is never seen
    verdict = _run(residuals_human=residuals).verdict
    assert not verdict.plausible and len(verdict.reasons) == 1
    assert "no leg target was tracked (tracked: wrist)" in verdict.reasons[0]


def test_the_pelvis_below_the_ankles_is_implausible():
    names = ("pelvis", "left_ankle", "right_ankle", "wrist")
    points = np.zeros((T, 4, 3))
    points[:, 1:3, 2] = 0.2  # ankles 0.2 m above the pelvis
    report = _run(names=names, robot_points=points)
    assert report.pelvis_over_ankles_m == pytest.approx(-0.2)
    assert report.verdict.reasons == (
        "the pelvis is 200 mm below the ankles (robot scale, median); check --up",)
    points[:, 0, 2] = 0.25  # upright
    assert _run(names=names, robot_points=points).verdict.plausible
    assert np.isnan(_run().pelvis_over_ankles_m)  # no ankle target: the rule cannot apply


def test_a_lower_body_rms_above_60_mm_is_implausible():
    just_under = _run(residuals_human=np.full((T, 2), MAX_PLAUSIBLE_LOWER_BODY_RMS_MM * 1e-3))
    assert just_under.verdict.plausible
    over = _run(residuals_human=np.full((T, 2), 0.061)).verdict
    assert over.reasons == ("lower-body RMS 61.0 mm, above 60 mm",)


@pytest.mark.parametrize(("frames", "plausible"), [(T // 2, True), (T // 2 + 1, False)])
def test_a_leg_joint_at_a_limit_for_over_half_the_clip_is_implausible(frames, plausible):
    q = np.tile(home_pose(), (T, 1))
    ankle = JOINT_NAMES.index("right_ankle_roll")
    q[:frames, ankle] = UPPER_LIMITS[ankle]
    waist = JOINT_NAMES.index("waist_pitch")
    q[:, waist] = LOWER_LIMITS[waist]  # pinned throughout, but not a leg joint
    verdict = _run(q=q).verdict
    assert verdict.plausible == plausible
    if not plausible:
        assert verdict.reasons == ("leg joint(s) at a limit for more than 50% of the clip: "
                                   "right_ankle_roll 50.5%",)


def test_an_implausible_verdict_is_in_the_table_and_the_dict():
    residuals = np.full((T, 2), 0.1)
    report = _run(residuals_human=residuals)
    assert "verdict: implausible: lower-body RMS 100.0 mm" in report.table()
    assert report.to_dict()["verdict"]["plausible"] is False
    assert plausibility(report) == report.verdict
    assert "--accept-implausible" in OVERRIDE


def test_given_issues_come_first_then_the_held_frames():
    held = np.zeros(T, bool)
    held[:3] = True
    report = _run(held=held)
    assert report.issues == ["a marker set note",
                             "3 frame(s) without any valid target: the previous pose is held"]
    assert report.held_frames == 3 and _run().issues == ["a marker set note"]
