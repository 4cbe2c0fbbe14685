"""The reference-gait report, and the one fall rule as its three users see it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoap2_description import JOINT_NAMES
from hoap2_description.poses import home_pose
from hoap2_description.sensors import SensorLog
from planner.runner import RunTargets, run_summary
from planner.walk_report import reference_walk_report
from sim import cli
from sim.simulation import Simulation

PERIOD = 0.01


def _log(foot_forces: np.ndarray, base_pose: np.ndarray, gyro: np.ndarray | None = None):
    n = len(foot_forces)
    joints = np.zeros((n, len(JOINT_NAMES)))
    return SensorLog(JOINT_NAMES, np.arange(n) * PERIOD, joints, joints,
                     np.zeros((n, 3)) if gyro is None else gyro, np.zeros((n, 3)),
                     foot_forces, base_pose, {"command_period": PERIOD})


def _walk(n_steps: int, yaw_end: float = 0.0):
    """Both feet 35 N for 1 s, then ``n_steps`` alternate 0.5 s single supports (70 N on one
    sole), then both again; the trunk moves 0.1 m forward per step and turns to ``yaw_end``."""
    phases = [np.tile([35.0, 35.0], (100, 1))]
    for step in range(n_steps):
        single = np.zeros((50, 2))
        single[:, 1 - step % 2] = 70.0  # the left foot swings first: right support
        phases += [single, np.tile([35.0, 35.0], (20, 1))]
    phases.append(np.tile([35.0, 35.0], (100, 1)))
    totals = np.vstack(phases)
    forces = np.repeat(totals / 4, 4, axis=1)  # four equal corner sensors per sole
    n = len(totals)
    progress = np.linspace(0.0, 1.0, n)
    base = np.zeros((n, 7))
    base[:, 0] = 0.1 * n_steps * progress
    base[:, 2] = 0.22
    base[:, 3:] = Rotation.from_euler("z", (yaw_end * progress)[:, None]).as_quat()
    return forces, base


def test_the_report_is_the_walk_analysis_with_the_planned_distance():
    forces, base = _walk(6, yaw_end=np.radians(4))
    report = reference_walk_report(_log(forces, base), planned_distance=0.6)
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
