"""The reference-gait report, and the one fall rule as its three users see it."""

from __future__ import annotations

import numpy as np
import pytest

from hoap2_description.poses import home_pose
from planner.runner import RunTargets, run_summary
from planner.walk_report import reference_walk_report
from sim import cli
from sim.simulation import Simulation


def test_the_report_is_the_walk_analysis_with_the_planned_distance(synthetic_walk):
    forces, base = synthetic_walk.walk(6, yaw_end=np.radians(4))
    report = reference_walk_report(synthetic_walk.log(forces, base), planned_distance=0.6)
    assert (report.steps, report.left_steps, report.right_steps) == (6, 3, 3)
    assert report.distance == pytest.approx(0.6)
    assert report.planned_distance == 0.6
    assert list(report.as_dict())[-1] == "planned_distance"
    text = report.format()
    assert "6 (left 3, right 3)" in text and "(planned 0.600 m)" in text


@pytest.mark.parametrize("push", [0.0, -50.0])
def test_hoap2_sim_the_walk_report_and_the_learning_loop_agree(push):
    """One simulated run, with and without a push that topples the robot: the replay summary,
    the walk report, the learning loop's run summary and the simulation's own latch agree."""
    simulation = Simulation()
    simulation.apply_push([0.0, push, 0.0], 0.2)
    targets = np.tile(home_pose(), (150, 1))
    log = simulation.run(targets)
    replay = cli.summary(log)
    report = reference_walk_report(log)
    run = run_summary(log, RunTargets(targets, 0, len(targets)))
    assert replay["fell"] == report.fell == run["fell"] == log.metadata["fallen"] == (push != 0)
    if report.fell:
        assert replay["fall_time"] == report.fall_time == run["fall_time"]
    assert run["distance"] == report.distance and run["steps"] == report.steps
    assert run["yaw_drift_deg"] == replay["yaw_drift_deg"] == report.yaw_drift_deg
    assert replay["base_drift"] == pytest.approx(np.hypot(report.distance, report.lateral_drift))
